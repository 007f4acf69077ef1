"""Lock-step stepping, strain gauges, beam state, diagnostics and command rejection over real DDS."""
import time

import numpy as np
import pytest

from graph_helpers import domain as graph_domain
from ros_required import require_ros

rclpy = require_ros()
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from strainbeam_msgs.msg import BeamState, StrainGauge, StrainGaugeArray  # noqa: E402
from strainbeam_msgs.srv import StepN  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.core import sensors, solvers  # noqa: E402
from graph_helpers import spin_until_exit  # noqa: E402
from test_solver_node_dds import _spawn  # noqa: E402


def _run_lockstep(steps, *params):
    domain = graph_domain()
    proc = _spawn(domain, "case:=hale_wing_aero", "pace:=lockstep", "aero_mode:=embedded", f"duration:={steps * 0.01}",
                  *params)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    got = {"state": [], "gauges": [], "one": [], "diag": []}
    try:
        node = rclpy.create_node("probe", context=ctx)
        node.create_subscription(BeamState, "beam/state", got["state"].append, 100)
        node.create_subscription(StrainGaugeArray, "strain_gauges", got["gauges"].append, 100)
        node.create_subscription(StrainGauge, "strain_gauges/root_bending", got["one"].append, 100)
        node.create_subscription(DiagnosticArray, "/diagnostics", got["diag"].append, 100)
        cmd = node.create_publisher(JointState, "control_surfaces/command", 10)
        cli = node.create_client(StepN, "strainbeam_solver/step_n")
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        assert cli.wait_for_service(timeout_sec=30)
        # discovery both ways: we see the node's publishers, and its command subscription has
        # matched our publisher (its side has our endpoints, the subscriptions announced before)
        topics = ("beam/state", "strain_gauges", "strain_gauges/root_bending", "/diagnostics")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not (
                all(node.count_publishers(t) > 0 for t in topics) and cmd.get_subscription_count() > 0):
            ex.spin_once(timeout_sec=0.05)
        assert cmd.get_subscription_count() > 0, "the solver never matched the command publisher"
        cmd.publish(JointState(name=["no_such_surface"], position=[0.1]))  # must be rejected, not fatal
        fut = cli.call_async(StepN.Request(steps=steps))
        ex.spin_until_future_complete(fut, timeout_sec=30)
        assert fut.result().success
        spin_until_exit(ex, proc)
    finally:
        rclpy.shutdown(context=ctx)
    return got


def test_lockstep_gauges_and_state_match_the_core():
    steps = 5
    got = _run_lockstep(steps)
    states = [m for m in got["state"] if m.step >= 1]
    assert [m.step for m in states] == list(range(1, steps + 1))
    # the core, stepped the same way
    case = load_case(resolve_case_path("hale_wing_aero"))
    system, _, _ = solvers.build_system(case)
    r = solvers.simulate(case, system, duration=steps * 0.01, record_nodes=False)
    np.testing.assert_allclose(states[-1].strain, r.eps[-1], rtol=1e-9, atol=1e-12)
    true = sensors.true_readings(case.gauges, [r.eps[-1]], [16.0], [20])
    last = got["gauges"][-1]
    assert [g.name for g in last.gauges] == ["root_bending", "root_torsion"]
    np.testing.assert_allclose([g.true_strain for g in last.gauges], true, rtol=1e-9)
    # and by hand from the node's own beam/state: the axial gauge 1 cm above the axis in element 0
    # reads eps_x + z kappa_y (strains per element ordered extension, torsion, flat, edge)
    eps_x, _, kappa_y, _ = states[-1].strain[0:4]
    assert last.gauges[0].true_strain == pytest.approx(eps_x + 0.01 * kappa_y, rel=1e-12)
    assert abs(kappa_y) > 1e-3  # the static aeroelastic wing is bent: a real reading
    # 1e-6 rms noise on a ~1e-3 root strain: readings differ from the truth, but not by much
    assert 0 < abs(last.gauges[0].strain - true[0]) < 1e-5
    assert len(got["one"]) >= steps and got["one"][-1].name == "root_bending"
    # the bad command was counted on /diagnostics and the run went on
    rejected = [int(kv.value) for d in got["diag"] for s in d.status for kv in s.values if kv.key == "rejected_commands"]
    assert rejected and max(rejected) == 1


def test_two_lockstep_runs_give_identical_messages():
    a = _run_lockstep(3)
    b = _run_lockstep(3)

    def by_stamp(msgs, values):
        return {(m.header.stamp.sec, m.header.stamp.nanosec): values(m) for m in msgs}

    # the start state is published before the probe's subscription may be matched, so a run can miss
    # it; every stepped message (after the StepN request) must be there, identical in both runs
    stepped = [(0, k * 10_000_000) for k in (1, 2, 3)]
    for key, values in (("gauges", lambda m: [g.strain for g in m.gauges]), ("state", lambda m: list(m.strain))):
        ga, gb = by_stamp(a[key], values), by_stamp(b[key], values)
        for stamp in stepped:
            assert stamp in ga and stamp in gb, (key, stamp)
            assert ga[stamp] == gb[stamp], (key, stamp)
        for stamp in set(ga) & set(gb):
            assert ga[stamp] == gb[stamp], (key, stamp)


def test_diagnostics_report_the_cores_momentum_and_energies():
    """The last /diagnostics of a lock-step run carries the invariants of its state, as the core's
    simulate records them for the same steps (energies, momenta, the work of the loads and the balance)."""
    steps = 10
    got = _run_lockstep(steps)
    last = [d for d in got["diag"] if any(kv.key == "step" and kv.value == str(steps) for kv in d.status[0].values)]
    assert last, "no /diagnostics of the last step"
    kv = {k.key: k.value for k in last[-1].status[0].values}
    case = load_case(resolve_case_path("hale_wing_aero"))
    system, _, _ = solvers.build_system(case)
    r = solvers.simulate(case, system, duration=steps * 0.01, record_nodes=False)
    for key, ref in (("kinetic_energy", r.kinetic_energy[-1]), ("strain_energy", r.strain_energy[-1]),
                     ("gravity_potential", r.gravity_potential[-1]), ("external_work", r.external_work[-1]),
                     ("energy_balance", r.energy_balance[-1])):
        assert float(kv[key]) == pytest.approx(ref, rel=1e-7, abs=1e-9), key
    for c, i in zip("xyz", range(3)):
        assert float(kv[f"angular_momentum_{c}"]) == pytest.approx(r.angular_momentum[-1][i], rel=1e-7, abs=1e-9)
        assert float(kv[f"momentum_{c}"]) == pytest.approx(r.momentum[-1][i], rel=1e-7, abs=1e-9)
    assert float(kv["strain_energy"]) > 0  # the static aeroelastic wing stores strain energy
