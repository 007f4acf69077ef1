"""Generalized-alpha against closed-form linear results, and energy on the beam."""
import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from cases import case
from strainbeam_ros.core import modal, solvers
from strainbeam_ros.core import structure as stc
from strainbeam_ros.core.integrators import generalized_alpha as ga
from strainbeam_ros.core.system import BeamSystem, Pose


@dataclass
class _Eval:
    M: np.ndarray
    f: np.ndarray

    def mass_times(self, x):
        return self.M_full @ x

    def residual(self, x):
        return self.M_full @ x + self.f


class LinearSystem:
    """m q'' + c q' + k q = 0 in the integrator's system contract."""

    nu = 0
    n_body = 0

    def iteration_matrix(self, ev, gp, bp):
        return self.M + gp * self.C_q + bp * self.K_q

    def __init__(self, m, c, k):
        self.M, self.C_q, self.K_q = np.atleast_2d(m), np.atleast_2d(c), np.atleast_2d(k)
        self.nq = self.M.shape[0]
        self.calls = 0

    def evaluate(self, q, qd, beta, pose, t, with_mass=True):
        self.calls += 1
        e = _Eval(self.M if with_mass else None, self.K_q @ q + self.C_q @ qd)
        e.M_full = self.M
        return e


def _run(sys_, q0, v0, dt, n, rho):
    p = ga.AlphaParams(rho_inf=rho, tolerance=1e-13, max_iterations=5)
    s = ga.initial_state(sys_, np.atleast_1d(q0), np.atleast_1d(v0), np.zeros(0), Pose())
    out = [s]
    for _ in range(n):
        s, info = ga.step(sys_, s, dt, p)
        out.append(s)
    return out


def test_rho_one_conserves_linear_energy_exactly():
    sdof = LinearSystem(2.0, 0.0, 50.0)
    traj = _run(sdof, 0.1, 0.0, 0.05, 2000, 1.0)
    E = [0.5 * 2.0 * s.qd[0] ** 2 + 0.5 * 50.0 * s.q[0] ** 2 for s in traj]
    np.testing.assert_allclose(E, E[0], rtol=1e-11)


def test_second_order_convergence_on_the_harmonic_oscillator():
    w = 5.0
    errs = []
    for dt in (0.02, 0.01, 0.005):
        traj = _run(LinearSystem(1.0, 0.0, w * w), 1.0, 0.0, dt, int(round(2.0 / dt)), 0.8)
        errs.append(abs(traj[-1].q[0] - np.cos(w * 2.0)))
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.1)
    assert errs[1] / errs[2] == pytest.approx(4.0, rel=0.1)


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.9])
def test_high_frequency_spectral_radius_is_rho_inf(rho):
    assert spectral_radius(1e6, rho) == pytest.approx(rho, abs=2e-4)
    # and resolved frequencies are (almost) undamped: rho(omega h = 0.05) within 1e-5 of 1
    assert spectral_radius(0.05, rho) == pytest.approx(1.0, abs=1e-5)
    if rho == 0.0:  # asymptotic annihilation in two steps
        traj = _run(LinearSystem(1.0, 0.0, 1e12), 1.0, 0.0, 1.0, 4, rho)
        assert abs(traj[-1].q[0]) < 1e-6


def spectral_radius(omega_h, rho):
    """Spectral radius of the linear undamped amplification matrix, built by stepping unit states."""
    sys_ = LinearSystem(1.0, 0.0, omega_h**2)
    p = ga.AlphaParams(rho_inf=rho, tolerance=1e-14, max_iterations=5)
    A = np.zeros((3, 3))
    for j in range(3):
        v = np.eye(3)[j]
        s = ga.State(0.0, np.array([v[0]]), np.array([v[1]]), np.array([-(omega_h**2) * v[0]]), np.array([v[2]]),
                     np.zeros(0), np.zeros(0), np.zeros(0), Pose())
        s1, _ = ga.step(sys_, s, 1.0, p)
        A[:, j] = [s1.q[0], s1.qd[0], s1.a[0]]
    return max(abs(np.linalg.eigvals(A)))


def test_beam_free_vibration_keeps_energy_within_documented_dissipation():
    # small-amplitude free vibration of the cantilever in its first mode; undamped structure.
    c = dataclasses.replace(case("cantilever_1m"), point_loads=())
    system = BeamSystem(stc.assemble(c))
    asm = system.asm
    m = modal.normal_modes(asm, count=1)
    w1 = 2 * np.pi * m.frequencies_hz[0]
    dt, n = 2e-3, 400
    for rho in (1.0, 0.6):
        # 0.1 /s of curvature rate: a tip swing of several per cent of the span, so geometrically nonlinear
        s = ga.initial_state(system, np.zeros(asm.n_eps), 0.1 * m.shapes[:, 0], np.zeros(0), Pose())
        p = ga.AlphaParams(rho_inf=rho, tolerance=1e-12)

        def energy(st):
            ev = system.evaluate(st.q, st.qd, st.u, st.pose, st.t, with_mass=False)
            return system.kinetic_energy(ev, st.u) + system.strain_energy(ev.eps)

        E = [energy(s)]
        for _ in range(n):
            s, _ = ga.step(system, s, dt, p)
            E.append(energy(s))
        E = np.array(E) / E[0]
        if rho == 1.0:  # no numerical dissipation: energy is constant even at this amplitude
            np.testing.assert_allclose(E, 1.0, atol=1e-8)
        else:
            # the decay rate (log-linear fit after the start-up steps) is the one the first mode's
            # spectral radius gives: E_n ~ rho(omega_1 h)^(2n)
            k = np.arange(20, n + 1)
            slope = np.polyfit(k, np.log(E[20:]), 1)[0]
            assert slope == pytest.approx(2 * np.log(spectral_radius(w1 * dt, rho)), rel=0.05)
            assert E[-1] < E[20]


def test_work_counters_stay_bounded_on_a_linear_problem():
    sdof = LinearSystem(np.eye(3), np.zeros((3, 3)), np.diag([1.0, 10.0, 100.0]))
    p = ga.AlphaParams(rho_inf=0.9, tolerance=1e-10)
    s = ga.initial_state(sdof, np.ones(3), np.zeros(3), np.zeros(0), Pose())
    for _ in range(50):
        s, info = ga.step(sdof, s, 0.01, p)
        # the tangent is exact for a linear constant-mass problem: one correction, one check
        assert info.iterations <= 2


def test_newton_on_a_damped_beam_converges_in_at_most_three_iterations():
    """The compiled step's iteration matrix M + gamma' C + beta' K must use the integrator's own
    gamma' = h g (1 - af) / (1 - am): with it Newton meets the tolerance in 2-3 iterations per step
    (measured); a wrong damping coefficient still converges, but in 4-6."""
    c = case("cantilever_1m", "structure.damping=0.002")
    system, _, _ = solvers.build_system(c)
    its = []
    r = solvers.simulate(c, system, duration=20 * c.transient.dt, record_nodes=False,
                         on_step=lambda s, info: its.append(info.iterations) if info else None)
    assert r.error is None and len(its) == 20
    assert max(its) <= 3, its
