"""What a bag holds, checked against docs/recording.md rather than against another bag:
the exact topic list of `simulate --out` (written out here), and for every message
log time = publish time = the message's own stamp, decoded by rclpy (not by our raw-CDR reader)
and equal to step * dt in integer nanoseconds; a writer not given a publish time stores the
log time, as read back by the independent `mcap` reader."""
import pytest

from ros_required import require_ros

require_ros()
from mcap.reader import make_reader  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.io.bag import BagWriter, read_messages  # noqa: E402
from strainbeam_ros.ros import offline  # noqa: E402
from strainbeam_ros.ros.messages import message_class  # noqa: E402

STEPS, DT_NS = 3, 10_000_000
# docs/ros_service.md (solver outputs; aero/state from the aero side) and docs/recording.md: an
# offline run holds what a lock-step launch records, less the solver <-> aero protocol; /diagnostics
# where the solver node publishes it, every 10th step and once at the end (ros/offline.py)
HALE_OFFLINE_TOPICS = {
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/beam/poses": "geometry_msgs/msg/PoseArray",
    "/beam/state": "strainbeam_msgs/msg/BeamState",
    "/strain_gauges": "strainbeam_msgs/msg/StrainGaugeArray",
    "/strain_gauges/root_bending": "strainbeam_msgs/msg/StrainGauge",
    "/strain_gauges/root_torsion": "strainbeam_msgs/msg/StrainGauge",
    "/body/odom": "nav_msgs/msg/Odometry",
    "/aero/state": "strainbeam_msgs/msg/AeroState",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/beam/markers": "visualization_msgs/msg/MarkerArray",
}


def _stamp_ns(msg) -> int:
    """The message's own stamp: its header's (Clock: the clock), a TFMessage's or MarkerArray's first
    element's."""
    if hasattr(msg, "clock"):
        st = msg.clock
    elif hasattr(msg, "header"):
        st = msg.header.stamp
    else:
        st = (msg.transforms if hasattr(msg, "transforms") else msg.markers)[0].header.stamp
    return st.sec * 1_000_000_000 + st.nanosec


@pytest.fixture(scope="module")
def offline_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("offline") / "bag"
    case = load_case(resolve_case_path("hale_wing_aero"))
    offline.record(case, path, duration=STEPS * DT_NS * 1e-9)
    return path


def test_offline_bag_holds_exactly_the_documented_topics(offline_bag):
    got = {}
    for m in read_messages(offline_bag):
        got.setdefault(m.topic, set()).add(m.type_name)
    assert got == {t: {ty} for t, ty in HALE_OFFLINE_TOPICS.items()}


def test_every_message_is_logged_and_published_at_its_own_stamp(offline_bag):
    per_topic = {}
    for m in read_messages(offline_bag):
        msg = deserialize_message(m.data, message_class(m.type_name))
        assert m.log_time_ns == m.publish_time_ns == _stamp_ns(msg), m.topic
        per_topic.setdefault(m.topic, []).append(m.log_time_ns)
    for topic, times in per_topic.items():
        if topic == "/diagnostics":
            assert times == [k * DT_NS for k in range(STEPS + 1) if k % 10 == 0 or k == STEPS], topic
        elif topic == "/tf_static":
            assert times == [0], topic  # once per run
        elif topic == "/beam/markers":
            assert times == [k * DT_NS for k in range(0, STEPS + 1, 3)], topic  # 30 Hz at dt = 10 ms
        else:
            assert times == [k * DT_NS for k in range(STEPS + 1)], topic  # the initial state and every step


def test_publish_time_defaults_to_the_log_time(tmp_path):
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    path = tmp_path / "b"
    with BagWriter(path) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for t in (5, 1_000_000_007, 3_000_000_000):
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t, 1_000_000_000)
            bag.write("/clock", t, serialize_message(c))
        bag.write("/clock", 4_000_000_000, serialize_message(Clock()), publish_time_ns=11)
    mcap_file = next(path.glob("*.mcap"))
    with open(mcap_file, "rb") as f:
        times = [(msg.log_time, msg.publish_time) for _, _, msg in make_reader(f).iter_messages()]
    assert times == [(5, 5), (1_000_000_007, 1_000_000_007), (3_000_000_000, 3_000_000_000), (4_000_000_000, 11)]
    assert [(m.log_time_ns, m.publish_time_ns) for m in read_messages(path)] == times
