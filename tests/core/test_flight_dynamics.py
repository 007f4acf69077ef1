"""Flight dynamics of the conventional HALE about its trim (core/flight_dynamics.py, flutter.linearize).

* The linear model predicts a short nonlinear transient from the trim plus a small perturbation.
* The rigid aircraft's phugoid against Lanchester's approximation corrected for the pitch damping of
  the long tail (quasi-static pitch; M_q and the static margin from strip theory and the geometry).
* The short period against the classical two-state (heave, pitch) approximation from the same model.
* The unloaded free structure: nine zero roots (the six rigid-body modes: three velocities, three rates
  with their three attitudes) and its free-free normal modes as +-i omega.
* Symmetry: the longitudinal roots have no lateral content and the lateral ones no longitudinal.
* The input matrix: thrust accelerates the aircraft at 1/m, the elevator trailing edge down pitches it down.
"""
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import flight_dynamics as fd, flutter, solvers, structure as stc
from strainbeam_ros.core import trim as tr
from strainbeam_ros.core.integrators import generalized_alpha as ga
from strainbeam_ros.core.system import BeamSystem, Pose

G = 9.80665
MASS = 2 * 16.0 * 0.75 + 10.0 * 0.08 + 2 * 2.5 * 0.08 + 2.5 * 0.08 + 50.0


def _case(*extra):
    return load_case(resolve_case_path("hale_aircraft"), list(extra))


@pytest.fixture(scope="module")
def rigid():
    case = _case()
    res = tr.trim(case, rigid=True)
    model = fd.linearize_trim(case, res, rigid=True)
    return case, res, model, fd.roots(model)


COARSE = tuple(f"structure.members.{i}.elements={n}" for i, n in enumerate((8, 8, 2, 2, 2, 2)))


@pytest.fixture(scope="module")
def flexible_coarse():
    case = _case(*COARSE)
    res = tr.trim(case)
    return case, res, fd.linearize_trim(case, res)


@pytest.mark.parametrize("which", ["rigid", "flexible"])
def test_the_linear_model_predicts_a_short_transient_from_a_perturbed_trim(which, request):
    if which == "rigid":
        case, res, model, _ = request.getfixturevalue("rigid")
    else:  # the deformed aircraft (tip 8 m up), 8 elements a half wing
        case, res, model = request.getfixturevalue("flexible_coarse")
    system = model.system
    # a nose-up pitch rate and a sink: the short period's and the heave's response
    d_beta = np.array([0.0, 0.0, -0.1, 0.01, 0.0, 0.0])
    u0 = np.concatenate([res.v_B + d_beta[:3], d_beta[3:], np.zeros(system.n_inflow)])
    state = ga.initial_state(system, res.q, np.zeros(system.nq), u0, Pose(zeta=res.zeta), 0.0)
    params = ga.AlphaParams.of(tr.trimmed_case(case, res, rigid=which == "rigid").transient)
    dt, n = 0.0025, 160
    for s, _ in solvers.trajectory(system, state, dt, n, params):
        pass
    y0 = np.zeros(model.A.shape[0])
    y0[model.body] = d_beta
    # the slow roots' modal superposition: the stiffened structure's 1e7 rad/s roots are far beyond the
    # step and beyond what a matrix exponential resolves next to the flight roots
    lam, V = np.linalg.eig(model.A)
    c = np.linalg.solve(V, y0)
    slow = np.abs(lam) < 1e3
    y = np.real(V[:, slow] @ (np.exp(lam[slow] * s.t) * c[slow]))
    pitch = 2.0 * np.arctan2(s.pose.zeta[1], s.pose.zeta[0]) - res.pitch
    got = np.concatenate([s.u[:6] - np.concatenate([res.v_B, np.zeros(3)]), [pitch]])
    want = np.concatenate([y[model.body], [y[model.pitch]]])
    change = np.abs(want - np.concatenate([d_beta, [0.0]]))
    assert change[3] > 0.3 * abs(d_beta[3]) and abs(want[6]) > 1e-4  # the perturbation has moved
    # the nonlinear steps and the linear model agree to 1 % of the perturbation's size (at dt = 0.01 s the
    # integrator's own error is 15 %: the inflow's -3 to -17 1/s lags need the small step)
    scale = np.array([0.1, 0.1, 0.1, 0.01, 0.01, 0.01, 0.001])
    assert np.all(np.abs(got - want) < 0.01 * scale), (got, want)
    if which == "flexible":  # and the wing's bending the perturbation started, to 5 %
        dq_nl, dq = s.q - res.q, y[:system.nq]
        assert np.linalg.norm(dq) > 1e-6
        assert np.linalg.norm(dq_nl - dq) < 0.05 * np.linalg.norm(dq)


def test_rigid_phugoid_is_lanchester_with_the_tails_pitch_damping(rigid):
    case, res, model, rs = rigid
    ph = fd.flight_roots(rs)["phugoid"]
    U = res.speed
    rho = case.aero.density
    lanchester = np.sqrt(2.0) * G / U
    # the long tail's pitch damping holds the angle of attack off the flight path's: with quasi-static pitch,
    # M_a da + M_q q = 0 and q = gamma_dot, the lift equation's mass grows by L_a M_q / (M_a U), so
    # omega^2 = (2 g^2 / U^2) / (1 + |M_q| / (m U x_sm)) (x_sm: the static margin, a length)
    y_cg = -(0.8 * 5.0 + 0.6 * 10.0) / MASS  # boom, tails (B_y aft negative), payload and wing at 0
    S_w, S_t = 32.0 * 1.0, 2 * 2.5 * 0.5
    y_w, y_t = 0.25, -10.0 + 0.125  # quarter chords: the wing's 0.25 m and the tail's 0.125 m ahead of the axis
    y_np = (S_w * y_w + S_t * y_t) / (S_w + S_t)  # 2 pi on every strip
    x_sm = y_cg - y_np
    M_q = -np.pi * rho * U * (S_w * (y_w - y_cg) ** 2 + S_t * (y_t - y_cg) ** 2)
    corrected = lanchester / np.sqrt(1.0 + abs(M_q) / (MASS * U * x_sm))
    assert abs(ph.s.imag) == pytest.approx(corrected, rel=0.05)
    assert abs(ph.s.imag) < 0.7 * lanchester  # the correction is what the model shows, not a detail
    # its speed-dominated eigenvector: forward velocity / U against the vertical velocity / U
    assert ph.longitudinal > 0.999


def test_short_period_against_the_two_state_approximation(rigid):
    _, res, model, rs = rigid
    Ar, _ = fd.quasi_static(model)
    four = np.linalg.eigvals(Ar)
    sp4 = four[np.argmax(np.abs(four))]
    # the classical approximation: constant speed, heave and pitch rate only (Z_w, Z_q, M_w, M_q)
    two = np.linalg.eigvals(Ar[1:3, 1:3])
    sp2 = two[np.argmax(two.imag)]
    assert abs(sp2 - sp4) < 0.05 * abs(sp4)
    assert sp4.real < 0 and abs(sp4) > 10 * abs(fd.flight_roots(rs)["phugoid"].s)  # separated from the phugoid
    # the full model's short-period roots are the same motion, lagged by the inflow: same size
    sp = [r.s for r in rs if r.label == "short period"]
    assert sp and all(0.4 * abs(sp4) < abs(z) < 1.5 * abs(sp4) and z.real < 0 for z in sp)


def test_the_unloaded_free_structure_keeps_its_rigid_body_roots():
    case = _case(*(f"structure.members.{i}.elements={n}" for i, n in enumerate((4, 4, 2, 2, 2, 2))),
                 "structure.gravity=[0,0,0]")
    asm = stc.assemble(case)
    system = BeamSystem(asm)
    E, F = flutter.linearize(system, np.zeros(system.nq))
    s = sla.eig(F, E, right=False)
    s = s[np.isfinite(s)]
    w = np.sort(np.abs(s))
    modes = solvers.modes_of(replace(case, aero=None))
    w1 = 2 * np.pi * modes.frequencies_hz[0]
    assert np.count_nonzero(w < 1e-6 * w1) == 9  # 6 velocities + 3 attitudes
    assert w[9] > 0.5 * w1
    for f in modes.frequencies_hz[:6]:
        assert np.min(np.abs(s - 2j * np.pi * f)) < 1e-4 * 2 * np.pi * f
    assert np.abs(s.real).max() < 1e-6 * np.abs(s).max()  # undamped


def test_longitudinal_and_lateral_roots_decouple(rigid):
    _, _, model, rs = rigid
    by = fd.flight_roots(rs)
    for name in ("phugoid", "short period", "Dutch roll", "roll subsidence", "spiral", "heading"):
        assert name in by, name
    for name in ("phugoid", "short period"):
        assert by[name].longitudinal > 1 - 1e-9
    for name in ("Dutch roll", "roll subsidence", "spiral", "heading"):
        assert by[name].longitudinal < 1e-9
    # the eigenvector's lateral states themselves, not only the label's measure
    s, V = sla.eig(model.A)
    lat = [model.index(k) for k in fd.LATERAL]
    lon = [model.index(k) for k in fd.LONGITUDINAL]
    j = int(np.argmin(np.abs(s - by["phugoid"].s)))
    assert np.linalg.norm(V[lat, j]) < 1e-8 * np.linalg.norm(V[lon, j])
    j = int(np.argmin(np.abs(s - by["Dutch roll"].s)))
    assert np.linalg.norm(V[lon, j]) < 1e-8 * np.linalg.norm(V[lat, j])


def test_the_input_matrix_is_the_elevators_and_the_engines(rigid):
    """B's columns against physics, once the strains and the inflow have followed (the instantaneous
    response sees only the mass near B: the elastic coordinates are free in the mass matrix): a thrust step
    accelerates the whole aircraft forward at 1/m along the engine's line (B_y, through the centre of
    mass's height to 3 mm), a trailing-edge-down elevator pitches it nose down."""
    _, res, model, _ = rigid
    _, Br = fd.quasi_static(model)
    assert Br[0, 1] == pytest.approx(1.0 / MASS, rel=0.02)  # d v_y_dot / d T
    assert abs(Br[2, 1]) < 0.01 * abs(Br[2, 0]) / 0.1  # no pitch from the thrust, next to 0.1 rad of elevator / N
    assert Br[2, 0] < 0  # d omega_x_dot / d delta_e: nose down
    assert model.input_names == ("elevator", "thrust")
    assert model.state_names[model.pitch] == "pitch" and model.state_names[model.pitch_rate] == "omega_x"
