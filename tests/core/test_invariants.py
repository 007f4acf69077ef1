"""The invariants a run records (step.s6_run.outputs and work_step): linear and angular momentum about
G's origin, kinetic, strain and gravity potential energy, the work of the external loads and of the
structural damping, and their balance E_kin + E_strain + V_grav - W_ext + W_damp, against the laws they
obey: momentum conservation of a free beam under self-equilibrated loads and of a spinning one, the
energy balance of a cantilever under a dead load (exact to O(dt^2) with rho_inf = 1, dissipative below
it), gravity potential against the generalized gravity force, and free fall."""
import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from cases import case
from strainbeam_ros.core import solvers
from strainbeam_ros.core.model import BodyInitial
from strainbeam_ros.core.rigid_body import quat_multiply, quat_to_matrix
from strainbeam_ros.core.step import s6_run
from strainbeam_ros.core.system import Pose
from strainbeam_ros.io.results import result_arrays

M_BEAM, L_BEAM = 0.6, 6.0  # the free beam: 0.1 kg/m over 6 m


def _run(c, duration, dt, **kw):
    c = dataclasses.replace(c, transient=dataclasses.replace(c.transient, duration=duration, dt=dt, **kw))
    system, _, _ = solvers.build_system(c)
    r = solvers.simulate(c, system, record_nodes=False)
    assert r.error is None
    return r


def _attitude(roll, pitch):
    q_roll = np.array([np.cos(roll / 2), 0.0, np.sin(roll / 2), 0.0])
    q_pitch = np.array([np.cos(pitch / 2), np.sin(pitch / 2), 0.0, 0.0])
    return quat_multiply(q_roll, q_pitch)


def _drift(x):
    x = np.asarray(x)
    return np.abs(x - x[0]).max()


def test_free_beam_under_self_equilibrated_loads_keeps_linear_and_angular_momentum():
    # the paper's five 5 Hz dead forces (sum and moment about the mid-span zero, the deformation stays
    # symmetric), on a beam that also drifts away from G's origin: H about the origin is m P_B x v_B
    P0, v0 = np.array([0.5, 2.0, -1.0]), np.array([1.0, -0.5, 0.3])
    base = dataclasses.replace(case("free_beam_6m"), body=BodyInitial(velocity=tuple(v0), position=tuple(P0)))
    impulse = 2 * 44.0 / (2 * np.pi * 5.0)  # of F0 over a half period, N s
    drift = []
    for dt in (0.005, 0.0025):
        r = _run(base, 0.3, dt)
        P, H = np.array(r.momentum), np.array(r.angular_momentum)
        np.testing.assert_allclose(P[0], M_BEAM * v0, rtol=1e-12)
        np.testing.assert_allclose(H[0], M_BEAM * np.cross(P0, v0), rtol=1e-12)
        assert np.max(r.external_work) > 10.0  # the loads do work on the beam (J)
        drift.append((_drift(P), _drift(H), _drift(r.energy_balance)))
    # conserved to the integrator's second-order error (measured at 2.5 ms: 2.5e-4 N s, 4.7e-4 N m s,
    # 9.5e-3 J of 16 J of work; each a quarter of the 5 ms one)
    assert drift[1][0] < 1e-3 * impulse and drift[1][1] < 1e-3 * impulse * L_BEAM / 2
    assert drift[1][2] < 1e-3 * np.max(r.external_work)
    for coarse, fine in zip(*drift):
        assert coarse / fine == pytest.approx(4.0, rel=0.2)


def test_free_beam_spun_up_conserves_angular_momentum():
    # a flexible beam spinning about a non-principal axis from a rolled and pitched attitude, and moving:
    # the spin stretches and bends it (its inertia changes), H about G's origin does not
    q0 = _attitude(0.6, 0.3)
    w0, v0, P0 = np.array([2.0, 0.5, 1.0]), np.array([0.2, 0.0, -0.1]), np.array([0.0, 1.0, 0.5])
    c = dataclasses.replace(case("free_beam_6m"), point_loads=(), body=BodyInitial(
        angular_velocity=tuple(w0), velocity=tuple(v0), position=tuple(P0), orientation=tuple(q0)))
    # undeformed at t = 0: rod m L^2/12 about B_y and B_z plus the sections' inertias (Table 1) times L
    I_B = np.diag([1.3e-4 * L_BEAM, 5e-6 * L_BEAM + M_BEAM * L_BEAM**2 / 12,
                   1.25e-4 * L_BEAM + M_BEAM * L_BEAM**2 / 12])
    C = quat_to_matrix(q0)
    H0 = C @ I_B @ w0 + M_BEAM * np.cross(P0, C @ v0)
    drift = []
    for dt in (0.005, 0.0025):
        r = _run(c, 0.5, dt)
        H = np.array(r.angular_momentum)
        np.testing.assert_allclose(H[0], H0, rtol=1e-12)
        assert np.abs(np.array(r.strain_energy)).max() > 1e-6  # it does deform
        drift.append((_drift(r.momentum), _drift(H)))
    # measured at 2.5 ms: 2.6e-7 N s of 0.13, 4.3e-6 N m s of 1.9
    assert drift[1][0] < 1e-5 * np.linalg.norm(M_BEAM * v0) and drift[1][1] < 1e-5 * np.linalg.norm(H0)
    assert drift[0][1] / drift[1][1] == pytest.approx(4.0, rel=0.2)


def _cantilever(rho_inf, dt, duration=0.1, *overrides):
    # the paper's 1 m cantilever, its dead tip force 30 sin(20 t) N (Eq. 24), from rest
    return _run(case("cantilever_1m", *overrides), duration, dt, rho_inf=rho_inf)


def test_cantilever_energy_balance_closes_to_second_order_with_rho_inf_one():
    errs = []
    for dt in (2e-3, 1e-3):
        r = _cantilever(1.0, dt)
        W = np.array(r.external_work)
        bal = np.array(r.energy_balance)
        assert bal[0] == 0.0 and W.max() > 0.5  # from rest; the load does work
        np.testing.assert_allclose(np.array(r.kinetic_energy) + np.array(r.strain_energy), r.energy, rtol=1e-12)
        errs.append(np.abs(bal).max() / W.max())
    assert errs[1] < 1e-5  # measured 9.7e-7 (3.7e-6 at 2 ms)
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.25)  # O(dt^2)


def test_cantilever_energy_balance_with_numerical_dissipation_only_loses_energy():
    # rho_inf < 1 dissipates (docs/numerics.md, "Dissipation"): the balance stays below zero, never above
    # it by more than the O(dt^2) error of the conserving scheme, and its deficit is far beyond that error
    r1 = _cantilever(1.0, 1e-3)
    r = _cantilever(0.0, 1e-3)
    bal = np.array(r.energy_balance)
    tol = np.abs(np.array(r1.energy_balance)).max()
    assert bal.max() < 2 * tol
    assert bal.min() < -100 * tol  # measured: rho_inf 0 down to -1.2e-3 of the work, rho_inf 1 within 1e-6


def test_structural_damping_work_is_what_the_balance_misses():
    r = _cantilever(1.0, 1e-3, 0.1, "structure.damping=1e-3")
    Wd = np.array(r.damping_work)
    bal = np.array(r.energy_balance)
    kin_strain_minus_work = np.array(r.energy) - np.array(r.external_work)
    assert Wd[-1] > 1e-3 * np.array(r.external_work).max()  # the damping takes its share
    assert np.abs(kin_strain_minus_work).max() > 100 * np.abs(bal).max()  # without W_damp it would not close
    assert np.abs(bal).max() < 1e-5 * np.array(r.external_work).max()


def test_gravity_potential_changes_by_minus_the_work_of_gravity():
    """dV/dq . dq = -Q_g . dq with the generalized gravity force Q_g of the equations of motion
    (f with gravity minus f without, at rest), by central differences about a bent, twisted state."""
    g = "structure.gravity=[1.5,-2.0,-9.81]"
    on = solvers.build_system(case("cantilever_1m", g, "loads.points=[]"))[0]
    off = solvers.build_system(case("cantilever_1m", "loads.points=[]"))[0]
    rng = np.random.default_rng(3)
    q = 0.05 * rng.standard_normal(on.nq)
    dq = rng.standard_normal(on.nq)
    zero = np.zeros(on.nq)
    state = SimpleNamespace(u=np.zeros(0), pose=Pose())

    def V(qq):
        ev = on.evaluate(qq, zero, np.zeros(0), Pose(), 0.0, with_mass=False)
        return solvers._recorded(on, state, 0, ev)[1][s6_run.GRAVITY_POTENTIAL]

    h = 1e-6
    dV = (V(q + h * dq) - V(q - h * dq)) / (2 * h)
    f_on = on.evaluate(q, zero, np.zeros(0), Pose(), 0.0, with_mass=False).f
    f_off = off.evaluate(q, zero, np.zeros(0), Pose(), 0.0, with_mass=False).f
    minus_Qg = f_on - f_off  # f = ... - J^T M g: minus the generalized gravity force
    assert abs(dV) > 1e-2
    assert dV == pytest.approx(minus_Qg @ dq, rel=1e-7)


def test_free_fall_trades_gravity_potential_for_kinetic_energy():
    g = np.array([0.0, 0.0, -9.81])
    base = case("free_beam_6m", "structure.members.0.elements=2", "structure.members.1.elements=2",
                f"structure.gravity=[{g[0]},{g[1]},{g[2]}]")
    c = dataclasses.replace(base, point_loads=(), body=BodyInitial(orientation=tuple(_attitude(0.5, 0.3)),
                                                                   position=(0.0, 0.0, 2.0)))
    r = _run(c, 0.3, 0.005)
    t = np.array(r.t)
    np.testing.assert_allclose(r.gravity_potential, M_BEAM * 9.81 * (2.0 - 0.5 * 9.81 * t**2), rtol=1e-9)
    np.testing.assert_allclose(r.kinetic_energy, 0.5 * M_BEAM * (9.81 * t) ** 2, rtol=1e-9, atol=1e-12)
    bal = np.array(r.energy_balance)
    assert np.abs(bal - bal[0]).max() < 1e-9 * abs(bal[0])


@pytest.mark.parametrize("loads", ["loads.points=[]", "structure.damping=1e-4"])
def test_block_and_per_step_runs_record_the_same_invariants(loads):
    c = case("free_beam_6m", "structure.gravity=[0,0,-9.81]", loads)
    c = dataclasses.replace(c, body=BodyInitial(angular_velocity=(0.3, 0.2, 0.1)),
                            transient=dataclasses.replace(c.transient, duration=0.02))
    system, _, _ = solvers.build_system(c)
    blocks = result_arrays(solvers.simulate(c, system, record_nodes=False))
    steps = result_arrays(solvers.simulate(c, system, record_nodes=False, on_step=lambda s, i: None))
    for k in ("momentum", "angular_momentum", "kinetic_energy", "strain_energy", "gravity_potential",
              "external_work", "damping_work", "energy_balance"):
        assert blocks[k].shape[0] == 9
        np.testing.assert_allclose(blocks[k], steps[k], rtol=1e-9, atol=1e-12)


def test_simulate_json_and_result_npz_carry_the_invariants(capsys, tmp_path):
    import json

    from strainbeam_ros import cli
    from strainbeam_ros.io.results import INVARIANT_FIELDS, load_results, write_results

    assert cli.main(["simulate", "cantilever_1m", "--duration", "0.05", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(INVARIANT_FIELDS) <= set(out)
    assert np.shape(out["angular_momentum"]) == (51, 3) and np.shape(out["energy_balance"]) == (51,)
    W = np.array(out["external_work"])
    assert W.max() > 0.1 and np.abs(out["energy_balance"]).max() < 1e-4 * W.max()
    c = case("cantilever_1m")
    r = _run(c, 0.01, 1e-3)
    write_results(tmp_path, r, c)
    arrays = load_results(tmp_path)["arrays"]
    for k in INVARIANT_FIELDS:
        np.testing.assert_array_equal(arrays[k], result_arrays(r)[k])
    np.testing.assert_allclose(arrays["energy_balance"], r.energy_balance, rtol=0, atol=0)


@pytest.mark.parametrize("follower", ["false", "true"])
def test_energy_balance_closes_under_distributed_dead_and_follower_loads(follower):
    load = ("loads.distributed=[{name: q, s_start: 0.5, s_end: 1.0, force: [0.0, 5.0, 40.0], "
            f"moment: [1.0, 0.0, 0.0], follower: {follower}, time: {{kind: sine, frequency: 20.0}}}}]")
    r = _cantilever(1.0, 1e-3, 0.1, "loads.points=[]", load)
    W = np.array(r.external_work)
    assert W.max() > 0.1
    assert np.abs(np.array(r.energy_balance)).max() < 1e-5 * W.max()


def test_work_record_of_a_self_stepped_run_counts_the_commanded_loads():
    # what a node does: its own step loop with loads commanded at run time (inputs, held over a step):
    # a dead force and moment off a node, a follower force at the tip
    from strainbeam_ros.core.integrators import generalized_alpha as ga
    from strainbeam_ros.core.structure import AppliedLoad

    c = case("cantilever_1m", "loads.points=[]", "transient.rho_inf=1.0")
    system, _, _ = solvers.build_system(c)
    params = ga.AlphaParams.of(c.transient)
    s = solvers.initial(system, c)
    rec = solvers.WorkRecord(system, s)
    blind = solvers.WorkRecord(system, s)  # told nothing of the commanded loads
    dt = 1e-3
    for i in range(100):
        t = (i + 1) * dt
        inputs = {"applied_loads": [
            AppliedLoad(0, 0.73, force=(0.0, 3.0, 25.0 * np.sin(20 * t)), moment=(0.0, np.sin(20 * t), 0.0)),
            AppliedLoad(0, 1.0, force=(0.0, 0.0, 5.0 * np.cos(20 * t)), follower=True)]}
        s, info = ga.step(system, s, dt, params, inputs)
        rec.advance(s, info.evaluation, dt, inputs)
        blind.advance(s, info.evaluation, dt)
    inv = rec.invariants(s, info.evaluation)
    assert inv["external_work"] > 0.1 and inv["kinetic_energy"] + inv["strain_energy"] > 0.1
    assert abs(inv["energy_balance"]) < 1e-5 * inv["external_work"]  # measured 3e-6
    off = blind.invariants(s, info.evaluation)
    assert off["external_work"] == 0.0 and off["energy_balance"] == pytest.approx(inv["external_work"], rel=1e-4)


def test_timeseries_csv_carries_the_invariants_after_the_kinematics(tmp_path):
    import csv

    from strainbeam_ros.io.results import write_results

    c = case("free_beam_6m", "structure.gravity=[0,0,-9.81]")
    r = _run(c, 0.01, 0.0025)
    write_results(tmp_path, r, c)
    rows = list(csv.reader((tmp_path / "timeseries.csv").open()))
    head = rows[0]
    assert head[:10] == ["t", "tip_dx", "tip_dy", "tip_dz", "tip_vx", "tip_vy", "tip_vz", "body_vx", "body_vy", "body_vz"]
    assert head[10:] == ["momentum_x", "momentum_y", "momentum_z", "angular_momentum_x", "angular_momentum_y",
                         "angular_momentum_z", "kinetic_energy", "strain_energy", "gravity_potential",
                         "external_work", "damping_work", "energy_balance"]
    data = np.array(rows[1:], float)
    assert data.shape == (5, 22)
    np.testing.assert_allclose(data[:, head.index("energy_balance")], r.energy_balance, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(data[:, 13:16], np.array(r.angular_momentum), rtol=1e-9, atol=1e-15)
