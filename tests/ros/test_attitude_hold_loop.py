"""The aircraft in the loop over real DDS: the solver (free-flying hale_aircraft from trim, embedded aero,
lock-step on commands) and the pitch-attitude hold node (body/odom in, the `elevator` control out), each in
its own process, through a 1-cosine gust.  Closed loop, the pitch excursion is below the open loop's (the
same harness with the node disabled: the trim's elevator at the same instants), and both runs are the core's
(control/attitude_hold.fly: the same law sampling the same states through core.solvers.simulate) to round-off:
the same commands at the same stamps, the same attitudes."""
import os
import time

import numpy as np
import pytest

from ros_required import require_ros  # noqa: E402

rclpy = require_ros()
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.event_handler import SubscriptionEventCallbacks  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from graph_helpers import domain as graph_domain, spawn, spin_until_exit, terminate  # noqa: E402
from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.control import attitude_hold as ah  # noqa: E402
from strainbeam_ros.core import trim as tr  # noqa: E402
from strainbeam_ros.core.rigid_body import quat_to_matrix  # noqa: E402
from strainbeam_ros.ros import frames  # noqa: E402

DURATION = 2.0
SETS = ["structure.members.0.elements=8", "structure.members.1.elements=8", "transient.initial=trim",
        f"transient.duration={DURATION}", "aero.gust.amplitude=1.5", "aero.gust.length=20.0", "aero.gust.start=5.0"]
OVERRIDES = "overrides:=[" + ", ".join(f"'{s}'" for s in SETS) + "]"


def _pitch_of(pose) -> float:
    """theta of B from a beam/poses entry of the first member's root node (its frame is B's): REP-103 back to
    the paper's axes."""
    o = pose.orientation
    return ah.pitch(frames.rotation_from_ros(quat_to_matrix(np.array([o.w, o.x, o.y, o.z]))))


def _loop(enabled: bool, meanwhile=lambda: None):
    """One run over DDS: (pitch by stamp, commands by stamp, the last diagnostics, what `meanwhile` gave: it
    runs once the controller is started, while it starts up)."""
    domain = graph_domain()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    procs = []
    try:
        node = rclpy.create_node("probe", context=ctx)
        qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        pitch, cmds, diags = {}, {}, []

        def ns(stamp):
            return stamp.sec * 10**9 + stamp.nanosec

        # the probe reads beam/poses, not body/odom: the solver starts once a controller listens there
        node.create_subscription(PoseArray, "beam/poses", lambda m: pitch.__setitem__(ns(m.header.stamp),
                                                                                   _pitch_of(m.poses[0])), qos)
        matched = []
        node.create_subscription(JointState, "control_surfaces/command", lambda m: cmds.__setitem__(
            ns(m.header.stamp), (list(m.name), list(m.position))), qos,
            event_callbacks=SubscriptionEventCallbacks(matched=lambda info: matched.append(info.current_count)))
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        procs.append(spawn(domain, "attitude_hold_node", "case:=hale_aircraft", OVERRIDES,
                           f"enabled:={str(enabled).lower()}"))
        extra = meanwhile()
        # the probe hears the node's first command (stamped t = 0) only if it is matched before the solver runs
        t_end = time.monotonic() + 600
        while not (matched and matched[-1] > 0) and time.monotonic() < t_end and procs[0].poll() is None:
            ex.spin_once(timeout_sec=0.05)
        assert matched and matched[-1] > 0, "the attitude hold node's command publisher never matched the probe"
        solver = spawn(domain, "solver_node", "case:=hale_aircraft", OVERRIDES, "aero_mode:=embedded",
                       "pace:=lockstep", "lockstep_trigger:=command", "wait_for_subscribers:=1",
                       "aero_startup_timeout:=600.0", "command_timeout:=120.0")
        procs.append(solver)
        spin_until_exit(ex, solver, timeout=900, drain=60)
        last = {kv.key: kv.value for kv in diags[-1].status[0].values}
        return pitch, cmds, last, extra
    finally:
        terminate(procs)
        rclpy.shutdown(context=ctx)


@pytest.mark.slow
def test_attitude_hold_in_the_loop_is_the_core_run_and_cuts_the_pitch_excursion():
    case = load_case(resolve_case_path("hale_aircraft"), SETS)
    res = tr.trim(case)
    trim = ah.Trim(res.pitch, res.elevator)
    flying = tr.trimmed_case(case, res)
    n = int(round(DURATION / case.transient.dt))
    excursion = {}
    gains = None
    for enabled in (True, False):
        # the gains as the node designs them (at its start-up, at the same time)
        pitch, cmds, diag, designed = _loop(enabled, (lambda: ah.gains_for(case, res).gains) if enabled else
                                            (lambda: None))
        gains = designed or gains
        core = ah.fly(flying, trim, gains if enabled else None)
        assert core.error is None and len(core.t) == n
        stamps = sorted(pitch)
        assert len(stamps) == n + 1  # every state published, the initial one too
        assert diag["command_timeouts"] == "0"  # lock-step: one command per step, none waited for in vain
        # the node answered every state but the last with the law's command, named as the case's control
        want = {int(round(t * 1e9)): d for t, d in zip(core.t, core.elevator)}
        assert set(want) <= set(cmds)
        got = np.array([cmds[k][1][0] for k in sorted(want)])
        assert all(cmds[k][0] == ["elevator"] for k in want)
        np.testing.assert_allclose(got, [want[k] for k in sorted(want)], rtol=0, atol=1e-11)
        # the attitudes it flew are the core run's
        theta = np.array([pitch[k] for k in stamps[:n]])
        print(f"enabled {enabled}: largest difference to the core run: command {np.abs(got - [want[k] for k in sorted(want)]).max():.1e} rad, pitch {np.abs(theta - core.pitch).max():.1e} rad")
        np.testing.assert_allclose(theta, core.pitch, rtol=0, atol=1e-11)
        excursion[enabled] = np.abs(theta - trim.pitch).max()
        if enabled:
            assert np.ptp(got) > 0  # the node drives the elevator
        else:
            np.testing.assert_array_equal(got, trim.elevator)
    print(f"pitch excursion over {DURATION} s: open loop {np.degrees(excursion[False]):.4f} deg, "
          f"closed loop {np.degrees(excursion[True]):.4f} deg")
    assert np.degrees(excursion[False]) > 0.1
    assert excursion[True] < excursion[False]
