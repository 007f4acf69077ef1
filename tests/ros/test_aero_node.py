"""The aero node in its own process owning the inflow (partitioned coupling) against the embedded
(monolithic) model: static tip within 0.5 %, 25 m/s LCO amplitude and frequency within 2 %; a
missing aero node is reported, not a hang."""
import os
import time

import numpy as np
import pytest

from ros_required import require_ros  # noqa: E402

rclpy = require_ros()
from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from strainbeam_msgs.msg import AeroState  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402
from graph_helpers import domain as graph_domain, spawn, terminate  # noqa: E402


def _run_graph(domain, duration, *solver_params, timeout=600.0, aero=True, overrides=()):
    """Run solver (+ aero) node to the end, both on the case with `overrides` (dotted --set strings);
    return {stamp_ns: tip (x, y, z)} and the aero states seen."""
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    procs = []
    try:
        node = rclpy.create_node("probe", context=ctx)
        qos = QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
        tips, aero_states = {}, []
        node.create_subscription(PoseArray, "beam/poses", lambda m: tips.__setitem__(
            m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
            (m.poses[-1].position.x, m.poses[-1].position.y, m.poses[-1].position.z)), qos)
        # aero/state is volatile: the aero node's first state waits until this subscription (on the graph
        # before the solver starts) has matched its publisher
        sub_state = node.create_subscription(AeroState, "aero/state", aero_states.append, qos)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        if aero:
            procs.append(spawn(domain, "aero_node", "case:=hale_wing_aero", *_overrides(overrides)))
            # a volatile topic reaches only the readers matched when a state goes out, and the aero node's
            # wait covers only the subscribers its graph already shows: on a loaded machine its discovery
            # of this probe can lag the whole short run, so the solver starts once the two have matched
            t_end = time.monotonic() + timeout
            while time.monotonic() < t_end and sub_state.get_publisher_count() == 0 and procs[0].poll() is None:
                ex.spin_once(timeout_sec=0.05)
        solver = spawn(domain, "solver_node", "case:=hale_wing_aero", f"duration:={duration}",
                        "wait_for_subscribers:=1", *_overrides(overrides), *solver_params)
        procs.append(solver)
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end and solver.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        for _ in range(60):
            ex.spin_once(timeout_sec=0.02)
        # the last states may still be in flight when the solver exits
        t_end = time.monotonic() + 30.0
        while aero and len(aero_states) < len(tips) - 2 and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.05)
        code = solver.wait(timeout=30)
        out = solver.stdout.read()
        return code, out, tips, aero_states
    finally:
        terminate(procs)
        rclpy.shutdown(context=ctx)


def _overrides(overrides):
    return [f"overrides:={list(overrides)!r}"] if overrides else []


def _embedded(duration, overrides=()):
    case = load_case(resolve_case_path("hale_wing_aero"), list(overrides))
    system, _, _ = solvers.build_system(case)
    r = solvers.simulate(case, system, duration=duration, record_nodes=False)
    assert r.error is None
    return np.array(r.t), np.array(r.tip_position)


def _lco(t, z, window=30.0):
    """Amplitude (half peak-to-peak over the last `window` s) and frequency (mean period between upward
    zero crossings about the mean) of a tip history."""
    on = t >= t[-1] - window
    t, z = t[on], z[on]
    amp = 0.5 * np.ptp(z)
    d = z - z.mean()
    up = np.nonzero((d[:-1] < 0) & (d[1:] >= 0))[0]
    tc = t[up] - d[up] * (t[up + 1] - t[up]) / (d[up + 1] - d[up])
    return amp, 1.0 / np.mean(np.diff(tc))


def test_node_mode_static_state_and_motion_follow_the_embedded_model():
    code, out, tips, aero_states = _run_graph(graph_domain(), 0.5)
    assert code == 0, out
    t_ref, p_ref = _embedded(0.5)
    stamps = sorted(tips)
    assert len(stamps) == len(t_ref)  # every step, the initial state included
    z = np.array([tips[s][2] for s in stamps])
    # static aeroelastic tip: within 0.5 % (the scheme gives the embedded state to the tolerance)
    assert abs(z[0] - p_ref[0, 2]) < 0.005 * abs(p_ref[0, 2])
    assert abs(z[0] - p_ref[0, 2]) < 1e-6 * abs(p_ref[0, 2])
    assert np.max(np.abs(z - p_ref[:, 2])) < 1e-5
    # the aero node published its state at every committed step, for the one lifting member
    assert len(aero_states) >= len(t_ref) - 2
    a = aero_states[-1]
    assert a.header.frame_id == "wing" and len(a.lift) == 20 and len(a.inflow) == 120
    assert 0 < np.mean(a.lift) < 20 and all(np.isfinite(a.inflow))


def test_a_missing_aero_node_is_reported_not_a_hang():
    t0 = time.monotonic()
    code, out, tips, _ = _run_graph(graph_domain(), 0.1, "aero_startup_timeout:=2.0", aero=False, timeout=60)
    assert code == 3
    assert "no aero node" in out and "aero_mode:=embedded" in out
    assert time.monotonic() - t0 < 30


# A tip velocity seed of 3 m/s (the limit cycle's is about 4 m/s) instead of the case's 1 cm/s: the wing is
# in its limit cycle after ~30 s instead of ~70 s, and both runs start from the same seed.
LCO_SEED = ("transient.perturbation=3.0",)


@pytest.mark.slow
def test_node_mode_lco_matches_the_embedded_lco():
    duration = 40.0
    code, out, tips, _ = _run_graph(graph_domain(), duration, "publish_every:=2", timeout=1500, overrides=LCO_SEED)
    assert code == 0, out
    stamps = sorted(tips)
    t = np.array(stamps) * 1e-9
    z = np.array([tips[s][2] for s in stamps])
    assert t[-1] == pytest.approx(duration)
    assert len(t) == int(duration / 0.02) + 1  # every published step arrived
    t_ref, p_ref = _embedded(duration, LCO_SEED)
    amp, f = _lco(t, z, window=10.0)
    amp_ref, f_ref = _lco(t_ref[::2], p_ref[::2, 2], window=10.0)
    # the wing is in its limit cycle: the amplitude of the case's own 100 s run (0.385 m, test_lco.py)
    assert amp_ref == pytest.approx(0.385, rel=0.03)
    assert amp == pytest.approx(amp_ref, rel=0.02)
    assert f == pytest.approx(f_ref, rel=0.02)
    print(f"LCO node: amplitude {amp:.4f} m, {f:.4f} Hz; embedded: {amp_ref:.4f} m, {f_ref:.4f} Hz")
