"""A recorded lock-step launch (solver + aero node + recorder, real DDS) and `strainbeam simulate
--out` (no graph) hold the same topics, types, log times and messages, equal in every field
(floats bit for bit).

The raw CDR is not byte-identical: what the DDS writer puts on the wire (and the recorder
stores) differs from rclpy.serialization.serialize_message of the same message in alignment
padding (e.g. BeamState 5660 vs 5668 bytes; padding bytes not zeroed); both decode to equal
messages, which is what is compared."""
import os
import signal
import subprocess
import sys

from ros_required import require_ros

rclpy = require_ros()
from rclpy.serialization import deserialize_message  # noqa: E402
from strainbeam_msgs.srv import StepN  # noqa: E402

from strainbeam_ros.io.bag import bag_info, read_messages  # noqa: E402
from strainbeam_ros.ros.messages import message_class  # noqa: E402
from graph_helpers import domain as graph_domain, env as graph_env  # noqa: E402

STEPS = 12
# what `launch --record` must hold (docs/ros_service.md, docs/recording.md): the solver's outputs, the
# aero node's aero/state, /clock and /diagnostics; not the solver <-> aero protocol (aero/motion,
# aero/loads), /rosout or /parameter_events
RECORDED_TOPICS = {
    "/beam/poses": "geometry_msgs/msg/PoseArray",
    "/beam/state": "strainbeam_msgs/msg/BeamState",
    "/strain_gauges": "strainbeam_msgs/msg/StrainGaugeArray",
    "/strain_gauges/root_bending": "strainbeam_msgs/msg/StrainGauge",
    "/strain_gauges/root_torsion": "strainbeam_msgs/msg/StrainGauge",
    "/body/odom": "nav_msgs/msg/Odometry",
    "/aero/state": "strainbeam_msgs/msg/AeroState",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/beam/markers": "visualization_msgs/msg/MarkerArray",
}
ONCE = {"/tf_static"}  # latched: once per run
EVERY = {"/beam/markers": 3}  # outputs.MARKER_RATE_HZ at dt = 10 ms
DATA_TOPICS_EXCLUDED = {"/diagnostics"}  # wall-clock figures: differ between any two runs


def _by_topic(bag):
    out = {}
    for m in read_messages(bag):
        if m.topic not in DATA_TOPICS_EXCLUDED:
            out.setdefault(m.topic, []).append((m.log_time_ns, m.type_name, m.data))
    return {k: sorted(v) for k, v in out.items()}


def test_recorded_launch_equals_offline_bag(tmp_path):
    domain = graph_domain()
    env = graph_env(domain)
    duration = STEPS * 0.01
    launched = tmp_path / "launched"
    cli = [sys.executable, "-m", "strainbeam_ros.cli"]
    proc = subprocess.Popen(cli + ["launch", "hale_wing_aero", "--pace", "lockstep", "--duration", str(duration),
                                   "--record", str(launched)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("stepper", context=ctx)
        client = node.create_client(StepN, "/strainbeam_solver/step_n")
        assert client.wait_for_service(timeout_sec=90), "solver service never appeared"
        # no wait needed: the steps are queued, and the solver publishes its initial state (then
        # steps) only once the recorder hears every topic (wait_for_all_topics)
        fut = client.call_async(StepN.Request(steps=STEPS))
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.spin_until_future_complete(fut, timeout_sec=240)  # answered after the steps (start-up included)
        assert fut.result() is not None and fut.result().success
        out, _ = proc.communicate(timeout=240)
        assert proc.returncode == 0, out
    finally:
        if proc.poll() is None:  # the launcher stops its nodes on SIGINT; SIGKILL would orphan them
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
        rclpy.shutdown(context=ctx)
    offline = tmp_path / "offline"
    r = subprocess.run(cli + ["simulate", "hale_wing_aero", "--duration", str(duration), "--out", str(offline)],
                       env=env, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    assert bag_info(launched).finalized
    # the recorded topic list itself, before any filtering
    recorded = {}
    for m in read_messages(launched):
        recorded.setdefault(m.topic, set()).add(m.type_name)
        assert m.publish_time_ns == m.log_time_ns, m.topic  # docs/recording.md: both are sim time
    assert recorded == {t: {ty} for t, ty in RECORDED_TOPICS.items()}
    a, b = _by_topic(launched), _by_topic(offline / "bag")
    assert set(a) == set(b)
    assert "/aero/state" in a and "/strain_gauges/root_bending" in a
    for topic in a:
        want = 1 if topic in ONCE else len(range(0, STEPS + 1, EVERY.get(topic, 1)))
        assert len(a[topic]) == want, topic  # the initial state and every step (every k-th, once)
        assert [x[:2] for x in a[topic]] == [x[:2] for x in b[topic]], topic  # log times and types
        cls = message_class(a[topic][0][1])
        for (_, _, rec), (_, _, off) in zip(a[topic], b[topic]):
            assert rec[:2] == off[:2]  # the same CDR encapsulation (little-endian XCDR1)
            assert deserialize_message(rec, cls) == deserialize_message(off, cls), topic
