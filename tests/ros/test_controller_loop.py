"""Controller in the loop over real DDS: solver (lock-step on commands) + aero node + the example
strain-feedback controller, each in its own process.  Closed loop must cut the 25 m/s LCO tip
amplitude at least in half against open loop (the same harness with the controller disabled)."""
import os

import numpy as np
import pytest

from ros_required import require_ros  # noqa: E402

rclpy = require_ros()
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from graph_helpers import domain as graph_domain, spawn, spin_until_exit, terminate  # noqa: E402

DURATION = 20.0
OVERRIDES = "overrides:=['transient.perturbation=0.3']"  # a larger seed: the LCO grows within the run


def _loop(enabled: bool):
    domain = graph_domain()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    procs = []
    try:
        node = rclpy.create_node("probe", context=ctx)
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        tips, cmds, diags = {}, [], []
        node.create_subscription(PoseArray, "beam/poses", lambda m: tips.__setitem__(
            m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, m.poses[-1].position.z), qos)
        node.create_subscription(JointState, "control_surfaces/command", cmds.append, qos)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        procs.append(spawn(domain, "aero_node", "case:=hale_wing_flap", OVERRIDES))
        procs.append(spawn(domain, "controller_node", f"enabled:={str(enabled).lower()}"))
        solver = spawn(domain, "solver_node", "case:=hale_wing_flap", OVERRIDES, "pace:=lockstep",
                        "lockstep_trigger:=command", f"duration:={DURATION}", "wait_for_subscribers:=1")
        procs.append(solver)
        spin_until_exit(ex, solver, timeout=900, drain=60)
        stamps = sorted(tips)
        t = np.array(stamps) * 1e-9
        z = np.array([tips[s] for s in stamps])
        last = {kv.key: kv.value for kv in diags[-1].status[0].values}
        return t, z, cmds, last
    finally:
        terminate(procs)
        rclpy.shutdown(context=ctx)


@pytest.mark.slow
def test_strain_feedback_halves_the_lco_amplitude():
    runs = {}
    for enabled in (False, True):
        t, z, cmds, diag = _loop(enabled)
        assert len(t) == int(round(DURATION / 0.01)) + 1  # every step published
        # lock-step on commands: the solver waited for one command per step, none timed out
        assert diag["command_timeouts"] == "0"
        assert len(cmds) >= len(t) - 1
        window = t >= DURATION - 5.0
        runs[enabled] = 0.5 * np.ptp(z[window])
        deflections = np.array([c.position[0] for c in cmds])
        if enabled:
            assert 0 < np.max(np.abs(deflections)) <= 0.2
        else:
            assert np.all(deflections == 0.0)
    open_loop, closed_loop = runs[False], runs[True]
    print(f"tip amplitude over the last 5 s: open loop {open_loop:.4f} m, closed loop {closed_loop:.5f} m")
    assert open_loop > 0.1  # the LCO is there without control
    assert closed_loop <= 0.5 * open_loop
