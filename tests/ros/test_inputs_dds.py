"""Run-time inputs over real DDS: loads/external at a named station moves the beam exactly as the
core's AppliedLoad does; a bad load message is rejected, counted on /diagnostics, and the run goes on."""
import os
import time

import numpy as np

from ros_required import require_ros  # noqa: E402

rclpy = require_ros()
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseArray, Vector3  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from strainbeam_msgs.msg import ExternalLoad, ExternalLoadArray  # noqa: E402
from strainbeam_msgs.srv import StepN  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402
from strainbeam_ros.core import structure as stc  # noqa: E402
from strainbeam_ros.core.integrators import generalized_alpha as ga  # noqa: E402
from graph_helpers import domain as graph_domain, spawn, spin_until_exit  # noqa: E402

STEPS = 8
OVERRIDES = "overrides:=['loads.points=[]']"


def _core_tip_z(force_z):
    case = load_case(resolve_case_path("cantilever_1m"), ["loads.points=[]"])
    system, _, _ = solvers.build_system(case)
    tr = case.transient
    p = ga.AlphaParams.of(tr)
    s = solvers.initial(system, case)
    tip = system.asm.tip_node(case.tip_member)
    out = []
    loads = [stc.AppliedLoad(0, 1.0, force=(0.0, 0.0, force_z))]
    for _ in range(STEPS):
        s, info = ga.step(system, s, tr.dt, p, {"applied_loads": loads})
        out.append(info.evaluation.kin.p[tip, 2])
    return np.array(out)


def test_external_load_at_the_tip_station_and_a_rejected_one():
    domain = graph_domain()
    proc = spawn(domain, "solver_node", "case:=cantilever_1m", OVERRIDES, "pace:=lockstep",
                 f"duration:={STEPS * 1e-3}", "wait_for_subscribers:=1")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("probe", context=ctx)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        tips, diags = {}, []
        node.create_subscription(PoseArray, "beam/poses", lambda m: tips.__setitem__(
            m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.poses[-1].position.z), qos)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, qos)
        pub = node.create_publisher(ExternalLoadArray, "loads/external", qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        client = node.create_client(StepN, "/strainbeam_solver/step_n")
        assert client.wait_for_service(timeout_sec=60)
        while pub.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.05)
        bad = ExternalLoadArray(loads=[ExternalLoad(station="wingtip", force=Vector3(z=1.0))])
        good = ExternalLoadArray(loads=[ExternalLoad(station="tip", force=Vector3(z=30.0))])
        good.header.frame_id = bad.header.frame_id = "world"
        pub.publish(bad)
        pub.publish(good)
        t_end = time.monotonic() + 5
        while time.monotonic() < t_end and not any(d.status[0].level == b"\x01" for d in diags):
            ex.spin_once(timeout_sec=0.05)
        fut = client.call_async(StepN.Request(steps=STEPS))
        ex.spin_until_future_complete(fut, timeout_sec=30)
        spin_until_exit(ex, proc)
    finally:
        if proc.poll() is None:
            proc.terminate()
        rclpy.shutdown(context=ctx)
    warned = [d for d in diags if d.status[0].level == b"\x01"]
    assert warned and "unknown station 'wingtip'" in warned[0].status[0].message
    last = {kv.key: kv.value for kv in diags[-1].status[0].values}
    assert last["rejected_commands"] == "1"
    z = np.array([tips[k] for k in sorted(tips)][1:])  # the steps after the initial state
    ref = _core_tip_z(30.0)
    assert len(z) == STEPS
    assert np.abs(z[-1]) > 1e-4  # the load moved the tip
    assert np.allclose(z, ref, rtol=0, atol=1e-12)


def test_a_wrench_and_a_load_array_add_up_at_the_tip():
    """loads/wrench/<member>/tip (geometry_msgs/WrenchStamped, world frame) acts beside loads/external: 15 N
    through each move the tip exactly as the core's 30 N AppliedLoad does."""
    from geometry_msgs.msg import WrenchStamped

    member = load_case(resolve_case_path("cantilever_1m")).structure.members[0].name
    domain = graph_domain()
    proc = spawn(domain, "solver_node", "case:=cantilever_1m", OVERRIDES, "pace:=lockstep",
                 f"duration:={STEPS * 1e-3}", "wait_for_subscribers:=1")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("probe", context=ctx)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        tips, diags = {}, []
        node.create_subscription(PoseArray, "beam/poses", lambda m: tips.__setitem__(
            m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.poses[-1].position.z), qos)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, qos)
        arr = node.create_publisher(ExternalLoadArray, "loads/external", qos)
        wrench = node.create_publisher(WrenchStamped, f"loads/wrench/{member}/tip", qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        client = node.create_client(StepN, "/strainbeam_solver/step_n")
        assert client.wait_for_service(timeout_sec=60)
        while arr.get_subscription_count() == 0 or wrench.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.05)
        half = ExternalLoadArray(loads=[ExternalLoad(station="tip", force=Vector3(z=15.0))])
        w = WrenchStamped()
        w.wrench.force.z = 15.0  # REP-103 z is up, as the array's world-frame force
        arr.publish(half)
        wrench.publish(w)
        # a rejected message after each good one, on the same topic (in order): its diagnostic says the
        # good one before it has been taken
        bad_w = WrenchStamped()
        bad_w.header.frame_id = "body"
        wrench.publish(bad_w)
        arr.publish(ExternalLoadArray(loads=[ExternalLoad(station="wingtip", force=Vector3(z=1.0))]))

        def rejected(topic):
            return any(d.status[0].level == b"\x01" and f"rejected {topic}" in d.status[0].message for d in diags)

        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and not (rejected("loads/external") and rejected(f"loads/wrench/{member}/tip")):
            ex.spin_once(timeout_sec=0.05)
        assert rejected("loads/external") and rejected(f"loads/wrench/{member}/tip"), [d.status[0].message for d in diags]
        fut = client.call_async(StepN.Request(steps=STEPS))
        ex.spin_until_future_complete(fut, timeout_sec=120)
        spin_until_exit(ex, proc)
    finally:
        if proc.poll() is None:
            proc.terminate()
        rclpy.shutdown(context=ctx)
    z = np.array([tips[k] for k in sorted(tips)][1:])
    assert len(z) == STEPS
    assert np.allclose(z, _core_tip_z(30.0), rtol=0, atol=1e-12)
