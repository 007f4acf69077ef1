"""Thrust in the loop: thrust/command (sensor_msgs/JointState, position = N) converted and checked on its
own, the serialized thrust/state equal to the typed one, and over real DDS a lock-step run in which a
command above max_thrust is applied saturated (thrust/state and the tip both say so) while a bad command
is rejected and counted on /diagnostics, all under a launch namespace."""
import math
import subprocess
import time

import numpy as np
import pytest
import yaml

from ros_required import require_ros  # noqa: E402

rclpy = require_ros()
from builtin_interfaces.msg import Time  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from strainbeam_msgs.srv import StepN  # noqa: E402

from strainbeam_ros.config import load_case  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402
from strainbeam_ros.core.integrators import generalized_alpha as ga  # noqa: E402
from strainbeam_ros.core.thrust import ThrustActuators  # noqa: E402
from strainbeam_ros.ros import messages, outputs  # noqa: E402
from strainbeam_ros.ros import launcher  # noqa: E402
from graph_helpers import domain as graph_domain, env as graph_env, spin_until_exit  # noqa: E402

STEPS = 6
NS = "/uav"
MAX = 50.0
CASE = {
    "name": "thrust_tip",
    "structure": {
        "sections": {"s": {"stiffness": {"extension": 1.0e6, "torsion": 80.0, "flat_bending": 50.0,
                                         "edge_bending": 1250.0}, "mass": 0.1,
                   "inertia": {"torsion": 1.3e-4, "flat_bending": 5.0e-6, "edge_bending": 1.25e-4}}},
        "members": [{"name": "beam", "length": 1.0, "section": "s", "elements": 10}],
    },
    "loads": {"thrust": [{"name": "engine", "s": "tip", "direction": [0.0, 0.0, 1.0], "max_thrust": MAX},
                         {"name": "pusher", "s": 0.5, "thrust": 2.0, "max_thrust": 5.0}]},
    "transient": {"duration": STEPS * 1e-3, "dt": 1e-3},
}


@pytest.fixture
def case_file(tmp_path):
    p = tmp_path / "thrust_tip.yaml"
    p.write_text(yaml.safe_dump(CASE))
    return p


def _js(names, pos, frame="", sec=0):
    m = JointState(name=list(names), position=[float(x) for x in pos])
    m.header.frame_id = frame
    m.header.stamp = Time(sec=sec)
    return m


def test_thrust_commands_are_converted_and_checked():
    engines = ["engine", "pusher"]
    limits = messages.InputLimits(latest_ns=10**9)
    # beyond max_thrust is not refused here: the engine saturates it (core.thrust)
    assert messages.thrust_from_joint_state(_js(engines, [80.0, -1.0]), engines, limits) == {"engine": 80.0,
                                                                                               "pusher": -1.0}
    assert messages.thrust_from_joint_state(_js(["pusher"], [3]), engines) == {"pusher": 3.0}
    for bad, words in [
        (_js(["rotor"], [1.0]), "unknown engine 'rotor' (known: engine, pusher)"),
        (_js(["engine"], [math.nan]), "non-finite thrust for 'engine'"),
        (_js(["engine"], [math.inf]), "non-finite thrust for 'engine'"),
        (_js(["engine"], [1.0], frame="world"), "frame 'world': a thrust command takes an empty frame_id"),
        (JointState(name=["engine", "pusher"], position=[1.0]), "lengths name 2, position 1"),
        (_js(["engine"], [1.0], sec=2), "after the run's end at t = 1 s"),
    ]:
        with pytest.raises(messages.CommandError) as e:
            messages.thrust_from_joint_state(bad, engines, limits)
        assert words in str(e.value), str(e.value)


def test_thrust_state_is_the_applied_thrust_typed_and_serialized(case_file):
    case = load_case(case_file)
    system, _, _ = solvers.build_system(case)
    out = outputs.Outputs(case, system)
    s = solvers.initial(system, case)
    assert outputs.topic_types(case, False)["thrust/state"] == "sensor_msgs/msg/JointState"
    act = ThrustActuators(case)
    act.command("engine", 12.5)
    act.advance(1e-3, 1e-3)
    typed = dict(out.messages(s, None, 0, 0.0, thrust=(act.applied, act.rate)))["thrust/state"]
    data = dict(out.serialized(s, None, 0, 0.0, thrust=(act.applied, act.rate)))["thrust/state"]
    assert list(typed.name) == ["engine", "pusher"] and list(typed.position) == [12.5, 2.0]
    assert list(typed.velocity) == [12500.0, 0.0]  # N/s over the step (no max_rate: at once)
    back = deserialize_message(data, JointState)
    assert list(back.name) == list(typed.name) and list(back.position) == list(typed.position)
    assert list(back.velocity) == list(typed.velocity) and list(back.effort) == []
    # without actuators (simulate --out): the case's schedule
    plain = dict(out.messages(s, None, 0, 0.0))["thrust/state"]
    assert list(plain.position) == [0.0, 2.0] and list(plain.velocity) == [0.0, 0.0]


def _core_tip_z(case, thrust):
    """The tip height over STEPS steps with the engine at `thrust` N and the pusher at its 2 N (core only)."""
    system, _, _ = solvers.build_system(case)
    p = ga.AlphaParams.of(case.transient)
    s = solvers.initial(system, case)
    tip = system.asm.tip_node(case.tip_member)
    forces = {0: np.array([0.0, 0.0, thrust]), 1: np.array([0.0, 2.0, 0.0])}  # along each direction, in w
    out = []
    for _ in range(STEPS):
        s, info = ga.step(system, s, case.transient.dt, p, {"point_forces": forces})
        out.append(info.evaluation.kin.p[tip, 2])
    return np.array(out)


def test_a_thrust_command_over_the_limit_is_applied_saturated_and_a_bad_one_counted(case_file):
    """In a namespace, as `strainbeam launch --namespace uav` starts the solver (launcher._node_cmd)."""
    domain = graph_domain()
    cmd = launcher._node_cmd("strainbeam_ros.ros.solver_node", {"case": case_file, "pace": "lockstep",
                                                                "wait_for_subscribers": 1}, NS)
    proc = subprocess.Popen(cmd, env=graph_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("probe", context=ctx)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        tips, states, diags = {}, {}, []
        node.create_subscription(PoseArray, f"{NS}/beam/poses", lambda m: tips.__setitem__(
            messages.stamp_ns(m.header.stamp), m.poses[-1].position.z), qos)
        node.create_subscription(JointState, f"{NS}/thrust/state", lambda m: states.__setitem__(
            messages.stamp_ns(m.header.stamp), dict(zip(m.name, m.position))), qos)
        node.create_subscription(DiagnosticArray, f"{NS}/diagnostics", diags.append, qos)
        pub = node.create_publisher(JointState, f"{NS}/thrust/command", qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        client = node.create_client(StepN, f"{NS}/strainbeam_solver/step_n")
        assert client.wait_for_service(timeout_sec=120)
        while pub.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.05)
        pub.publish(_js(["engine"], [80.0]))  # above max_thrust: saturated at 50 N
        pub.publish(_js(["rotor"], [10.0]))  # unknown engine: rejected, after the good one (in order)
        pub.publish(_js(["engine"], [10.0], frame="world"))  # a frame: rejected

        def counts():
            d = [x for x in diags if any(kv.key == "thrust_rejected" for kv in x.status[0].values)]
            return {kv.key: kv.value for kv in d[-1].status[0].values} if d else {}

        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and counts().get("thrust_rejected") != "2":
            ex.spin_once(timeout_sec=0.05)
        assert counts().get("thrust_rejected") == "2", [d.status[0].message for d in diags]
        fut = client.call_async(StepN.Request(steps=STEPS))
        ex.spin_until_future_complete(fut, timeout_sec=120)
        assert fut.result() is not None and fut.result().success, fut.result()
        t_end = time.monotonic() + 60
        stamps = [n * 10**6 for n in range(1, STEPS + 1)]  # the steps' (the initial state may go unseen)
        while time.monotonic() < t_end and not all(k in tips and k in states for k in stamps):
            ex.spin_once(timeout_sec=0.05)
        spin_until_exit(ex, proc, drain=0)
    finally:
        if proc.poll() is None:
            proc.terminate()
        rclpy.shutdown(context=ctx)
    warned = [d.status[0].message for d in diags if d.status[0].level == b"\x01"]
    assert any("rejected thrust/command: unknown engine 'rotor'" in w for w in warned), warned
    last = counts()
    assert last["thrust_rejected"] == "2" and last["thrust_received"] == "3" and last["thrust_clipped"] == "1"
    assert [states[k] for k in stamps] == [{"engine": MAX, "pusher": 2.0}] * STEPS
    z = np.array([tips[k] for k in stamps])
    case = load_case(case_file)
    np.testing.assert_allclose(z, _core_tip_z(case, MAX), rtol=0, atol=1e-12)
    assert abs(z[-1]) > 1e-4 and np.abs(z - _core_tip_z(case, 80.0)).max() > 1e-5  # 50 N, not 80 N
