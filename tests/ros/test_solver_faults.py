"""A solver that diverges mid-run from an input it was allowed to take (a load the beam cannot carry,
inside a max_load_force the operator raised) reports it on /diagnostics (level 2) and the log, stops
stepping with every output at the last good step, and exits with code 3."""
import os
import time

from ros_required import require_ros

rclpy = require_ros()
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseArray, Vector3  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from strainbeam_msgs.msg import BeamState, ExternalLoad, ExternalLoadArray  # noqa: E402
from strainbeam_msgs.srv import StepN  # noqa: E402

from graph_helpers import domain as graph_domain, spawn  # noqa: E402


def test_divergence_is_reported_and_outputs_stay_at_the_last_good_step():
    domain = graph_domain()
    proc = spawn(domain, "solver_node", "case:=cantilever_1m", "overrides:=['transient.max_iterations=8']",
                 "pace:=lockstep", "duration:=0.05", "wait_for_subscribers:=1", "max_load_force:=1e10")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("probe", context=ctx)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        states, clocks, diags = [], [], []
        node.create_subscription(BeamState, "beam/state", states.append, qos)
        node.create_subscription(Clock, "/clock", clocks.append, qos)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, qos)
        pub = node.create_publisher(ExternalLoadArray, "loads/external", qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        node.create_subscription(PoseArray, "beam/poses", lambda m: None, qos)  # what wait_for_subscribers counts
        client = node.create_client(StepN, "/strainbeam_solver/step_n")
        assert client.wait_for_service(timeout_sec=60)

        def step(n):
            fut = client.call_async(StepN.Request(steps=n))
            ex.spin_until_future_complete(fut, timeout_sec=30)
            t_end = time.monotonic() + 10
            while time.monotonic() < t_end and (not states or states[-1].step < fut.result().step + n):
                ex.spin_once(timeout_sec=0.05)
                if proc.poll() is not None or any(d.status[0].level == b"\x02" for d in diags):
                    break

        t_end = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() > 0, "the solver never matched the loads publisher"
        # stamped for the step ending at 4 ms, sent before the first three steps are even asked for:
        # held until then (docs/ros_service.md), it has the whole first exchange to arrive; 1e9 N is
        # within the raised limit, so it is taken (the default limit, 1e6 N, would reject it)
        absurd = ExternalLoadArray(loads=[ExternalLoad(station="tip", force=Vector3(z=1e9), follower=True)])
        absurd.header.stamp.nanosec = 4_000_000
        pub.publish(absurd)
        step(3)
        assert states[-1].step == 3
        step(5)
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and proc.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        for _ in range(40):
            ex.spin_once(timeout_sec=0.02)
        code = proc.wait(timeout=30)
        log = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.terminate()
        rclpy.shutdown(context=ctx)
    assert code == 3, log
    assert "solver stopped" in log
    errors = [d for d in diags if d.status[0].level == b"\x02"]
    assert errors and "did not converge at step 4" in errors[0].status[0].message
    # every output stops at the last good step: states and clock agree, nothing after step 3
    assert states[-1].step == 3
    last_ns = states[-1].header.stamp.sec * 10**9 + states[-1].header.stamp.nanosec
    assert clocks[-1].clock.sec * 10**9 + clocks[-1].clock.nanosec == last_ns == 3_000_000
    kv = {k.key: k.value for k in errors[-1].status[0].values}
    assert kv["step"] == "3"
