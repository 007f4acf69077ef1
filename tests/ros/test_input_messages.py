"""Message -> core input conversion for loads/external and wind/command, and the solver node's input and
parameter checks, without a graph."""
import math

import numpy as np
import pytest

from ros_required import require_ros  # noqa: E402

require_ros()
from geometry_msgs.msg import Vector3, Vector3Stamped  # noqa: E402
from strainbeam_msgs.msg import ExternalLoad, ExternalLoadArray  # noqa: E402

from strainbeam_ros.config import ConfigError, load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.ros import frames, messages, solver_node  # noqa: E402
from strainbeam_ros.ros.solver_node import _stations  # noqa: E402

STATIONS = _stations(load_case(resolve_case_path("cantilever_1m")))


def _one(**kw):
    return messages.applied_loads_from_msg(ExternalLoadArray(loads=[ExternalLoad(**kw)]), STATIONS)


def test_stations_arc_length_frames_and_follower():
    (tip,) = _one(station="tip", force=Vector3(x=1.0, y=2.0, z=3.0))
    # world (REP-103: x forward, y left) -> paper G (x right wing, y forward)
    assert tip.member == 0 and tip.s == 1.0 and tip.force == (-2.0, 1.0, 3.0) and not tip.follower
    (case_point,) = _one(station="tip_force", moment=Vector3(z=1.0))
    assert case_point.s == 1.0 and case_point.moment == (0.0, 0.0, 1.0)
    (mid,) = _one(member="beam", s=0.37, force=Vector3(x=1.0), follower=True)
    # follower loads are given along the local (w_x, w_y, w_z) axes: no conversion
    assert mid.s == 0.37 and mid.force == (1.0, 0.0, 0.0) and mid.follower
    (unnamed,) = _one(s=0.5, force=Vector3(z=1.0))  # one member: it may be left out
    assert unnamed.member == 0


@pytest.mark.parametrize("kw, text", [
    (dict(station="wingtip"), "unknown station 'wingtip'"),
    (dict(member="tail", s=0.1), "unknown member 'tail'"),
    (dict(s=1.5), "off the member"),
    (dict(s=-0.1), "off the member"),
    (dict(station="tip", force=Vector3(z=math.nan)), "non-finite"),
    (dict(station="tip", moment=Vector3(x=math.inf)), "non-finite"),
])
def test_bad_loads_are_rejected_with_the_reason(kw, text):
    with pytest.raises(messages.CommandError, match=text):
        _one(**kw)


def test_wind_message():
    m = Vector3Stamped(vector=Vector3(x=1.0, y=0.0, z=0.5))
    m.header.frame_id = "world"
    m.header.stamp.sec = 2
    start, w = messages.wind_from_msg(m)
    assert start == 2_000_000_000 and np.allclose(w, [0.0, 1.0, 0.5])  # ROS x forward = paper G y
    m.header.frame_id = "body"
    with pytest.raises(messages.CommandError, match="world frame"):
        messages.wind_from_msg(m)
    m.header.frame_id = ""
    m.vector.z = math.nan
    with pytest.raises(messages.CommandError, match="non-finite"):
        messages.wind_from_msg(m)


# ---- faults: frames, limits, stamps (issue "Hold up under faults"), without a graph ----

LIMITS = messages.InputLimits(max_force=1e6, max_moment=1e6, max_deflection_rate=100.0, latest_ns=300_000_000)


def _array(frame="", sec=0, **kw):
    m = ExternalLoadArray(loads=[ExternalLoad(**kw)])
    m.header.frame_id = frame
    m.header.stamp.sec = sec
    return m


def test_frames_known_to_the_solver():
    assert frames.known_frames("robot1/", ["wing"]) == ["robot1/world", "robot1/body", "wing"]
    assert frames.frame_error("", "robot1/") is None  # ROS's default header: the world frame
    assert frames.frame_error("robot1/world", "robot1/") is None
    assert "unknown frame 'world'" in frames.frame_error("world", "robot1/")  # prefix missing
    assert "not accepted here" in frames.frame_error("robot1/body", "robot1/")
    assert "unknown frame 'garbage'" in frames.frame_error("garbage", "", ["wing"])
    assert "not accepted here" in frames.frame_error("wing", "", ["wing"])


@pytest.mark.parametrize("msg, text", [
    (_array("garbage", station="tip"), "unknown frame 'garbage' (known: world, body"),
    (_array("body", station="tip"), "frame 'body' is not accepted here"),
    (_array("garbageworld", station="tip"), "unknown frame 'garbageworld'"),
    (_array(station="tip", force=Vector3(z=1e30)), "|force| = 1e+30 N exceeds max_load_force = 1e+06 N"),
    (_array(station="tip", force=Vector3(x=8e5, y=8e5)), "|force| = 1.13137e+06 N exceeds"),
    (_array(station="tip", moment=Vector3(y=-2e6)), "|moment| = 2e+06 N m exceeds max_load_moment"),
    (_array(sec=2**31 - 1, station="tip"), "stamped t = 2147483647 s, after the run's end at t = 0.3 s"),
])
def test_loads_beyond_frames_limits_and_stamps_are_rejected(msg, text):
    with pytest.raises(messages.CommandError) as e:
        messages.applied_loads_from_msg(msg, STATIONS, LIMITS)
    assert text in str(e.value)


def test_loads_at_the_limits_and_in_the_prefixed_world_are_taken():
    (ld,) = messages.applied_loads_from_msg(_array("r/world", station="tip", force=Vector3(z=1e6)), STATIONS,
                                            LIMITS, frame_prefix="r/")
    assert ld.force == (0.0, 0.0, 1e6)
    edge = _array(station="tip")
    edge.header.stamp.nanosec = 300_000_000  # the run's last step: still applies
    assert messages.applied_loads_from_msg(edge, STATIONS, LIMITS)
    # no limits given: anything finite goes (the offline callers)
    assert messages.applied_loads_from_msg(_array(station="tip", force=Vector3(z=1e30)), STATIONS)


def test_deflection_rate_limit_and_stamp():
    from sensor_msgs.msg import JointState

    surfaces = {"flap": (-0.2, 0.2)}
    ok = JointState(name=["flap"], position=[0.1], velocity=[-100.0])
    assert messages.deflections_from_joint_state(ok, surfaces, LIMITS) == {"flap": (0.1, -100.0)}
    with pytest.raises(messages.CommandError, match="deflection rate 1e\\+300 rad/s of 'flap' exceeds"):
        messages.deflections_from_joint_state(JointState(name=["flap"], position=[0.1], velocity=[1e300]),
                                              surfaces, LIMITS)
    late = JointState(name=["flap"], position=[0.1])
    late.header.stamp.sec = 2**31 - 1
    with pytest.raises(messages.CommandError, match="after the run's end"):
        messages.deflections_from_joint_state(late, surfaces, LIMITS)


def test_wind_frame_with_a_prefix():
    m = Vector3Stamped(vector=Vector3(x=1.0))
    m.header.frame_id = "r/world"
    assert messages.wind_from_msg(m, "r/world")[0] == 0
    m.header.frame_id = "garbageworld"
    messages.wind_from_msg(m)  # the aero node's prefix-agnostic check takes it
    with pytest.raises(messages.CommandError, match="unknown frame 'garbageworld'"):
        messages.wind_from_msg(m, "r/world")


def test_sequence_gaps_count_what_never_reached_the_callback():
    g = messages.SequenceGaps()
    assert [g.seen(s) for s in (5, 6, 9, 10, 20)] == [0, 0, 2, 0, 9]  # counted from the first one taken
    assert g.missing == 11
    assert g.seen(3) == 0 and g.seen(4) == 0  # a number at or below the last: a new publisher
    g.restart()
    assert g.seen(100) == 0 and g.seen(None) == 0 and g.missing == 11


def test_held_commands_take_over_at_their_stamp():
    h = messages.Held(capacity=2)
    h.put(0, "a", now_ns=0)
    assert h.at(1) == "a"
    h.put(30, "c", now_ns=1)  # stamped later: "a" holds until then
    h.put(20, "b", now_ns=1)
    assert [h.at(t) for t in (10, 20, 29, 30, 99)] == ["a", "b", "b", "c", "c"]
    h.put(50, "d", now_ns=40)
    h.put(60, "e", now_ns=40)
    with pytest.raises(messages.CommandError, match="already waiting"):
        h.put(70, "f", now_ns=40)
    h.put(10, "now", now_ns=40)  # stamped in the past: in force at once, the later ones still wait
    assert h.at(41) == "now" and h.at(60) == "e"


@pytest.mark.parametrize("name, value, text", [
    ("rate", -5, "rate: must be a number > 0"), ("rate", math.nan, "got nan"), ("rate", "garbage", "'garbage'"),
    ("rate", True, "must be a number"), ("pace", "garbage", "must be one of 'fast', 'realtime', 'lockstep'"),
    ("publish_every", 0, "integer >= 1"), ("publish_every", 2.5, "integer >= 1"),
    ("aero_timeout", 0.0, "number > 0"), ("aero_timeout", math.inf, "finite"),
    ("max_load_force", math.nan, "got nan"), ("max_deflection_rate", -1.0, "number > 0"),
    ("case", "/etc/shadow", "case is read-only while running"), ("modes", 3, "modes is read-only while running"),
    ("aero_mode", "embedded", "aero_mode is read-only while running (live: pace, rate, publish_every"),
])
def test_parameter_rules_refuse_with_the_reason(name, value, text):
    current = dict(solver_node.PARAMETERS, case="cantilever_1m")
    used, reason = solver_node.check_change(name, value, current[name])
    assert used is None and text in reason


def test_parameter_rules_take_valid_values_and_check_start_up_values():
    assert solver_node.check_change("rate", 2, 1.0) == (2.0, None)  # an integer rate is a rate
    assert solver_node.check_change("max_load_force", math.inf, 1e6) == (math.inf, None)  # no limit
    assert solver_node.check_change("case", "cantilever_1m", "cantilever_1m") == ("cantilever_1m", None)
    assert solver_node.check_change("use_sim_time", True, False) == (True, None)  # rclpy's own
    assert solver_node.check_parameters(solver_node.PARAMETERS) == solver_node.PARAMETERS
    with pytest.raises(ConfigError, match="parameter publish_every: must be an integer >= 1, got 0"):
        solver_node.check_parameters(dict(solver_node.PARAMETERS, publish_every=0))


def test_a_wrench_is_a_dead_load_at_its_station_under_the_loads_rules():
    """loads/wrench/<station>: WrenchStamped in the world frame (REP-103 axes) -> the same AppliedLoad an
    ExternalLoadArray with that station gives; another frame, a limit, a bad stamp: rejected."""
    from geometry_msgs.msg import WrenchStamped

    w = WrenchStamped()
    w.header.frame_id = "world"
    w.wrench.force.x, w.wrench.force.z = 1.0, -3.0  # forward, down (REP-103)
    w.wrench.torque.y = 2.0
    (ld,) = messages.applied_loads_from_wrench(w, "tip", STATIONS)
    (ref,) = messages.applied_loads_from_msg(ExternalLoadArray(header=w.header, loads=[ExternalLoad(
        station="tip", force=w.wrench.force, moment=w.wrench.torque)]), STATIONS)
    assert ld == ref and not ld.follower
    assert np.allclose(ld.force, messages.frames.vector_from_ros([1.0, 0.0, -3.0]))
    w.header.frame_id = "body"
    with pytest.raises(messages.CommandError, match="frame"):
        messages.applied_loads_from_wrench(w, "tip", STATIONS)
    w.header.frame_id = ""
    w.wrench.force.x = 1e30
    with pytest.raises(messages.CommandError, match="max_load_force"):
        messages.applied_loads_from_wrench(w, "tip", STATIONS, LIMITS)
