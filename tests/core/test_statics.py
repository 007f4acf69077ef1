"""Nonlinear statics against closed-form and classical large-deflection solutions."""
import dataclasses

import numpy as np
import pytest

from helpers import TABLE1, cantilever, tip_load
from strainbeam_ros.core import solvers
from strainbeam_ros.core.model import Section, StaticSettings, Structure
from strainbeam_ros.core.system import BeamSystem
from strainbeam_ros.core import structure as stc


def _solve(case, **kw):
    case = dataclasses.replace(case, static=StaticSettings(**kw))
    system, _, _ = solvers.build_system(case)
    return solvers.static(system, case.static)


def test_tip_moment_bends_into_the_exact_circle():
    kappa = np.pi / 2  # quarter circle: M = EI kappa
    r = _solve(cantilever(10, loads=[tip_load(moment=(0, 50.0 * kappa, 0))]))
    np.testing.assert_allclose(r.kin.p[-1], [np.sin(kappa) / kappa, 0, -(1 - np.cos(kappa)) / kappa], atol=1e-9)


# Dead tip force on a cantilever, P L^2 / EI = 1: Bisshopp & Drucker (1945) elastica,
# tip deflection w/L = 0.30174, axial shortening u/L = 0.05643.
@pytest.mark.parametrize("tangent", ["full", "constant"])
def test_dead_tip_force_elastica_converges_to_bisshopp_drucker(tangent):
    errs = []
    for n in (10, 20, 40):
        r = _solve(cantilever(n, loads=[tip_load((0, 0, -50.0))]), load_steps=2, tangent=tangent,
                   max_iterations=200)
        p = r.kin.p[-1]
        errs.append(abs(-p[2] - 0.30174))
        if n == 40:
            assert -p[2] == pytest.approx(0.30174, rel=1e-3)
            assert 1 - p[0] == pytest.approx(0.05643, rel=2e-3)
    assert errs[0] > errs[1] > errs[2]  # mesh convergence


def _elastica_tip(P, L=1.0, EI=50.0, follower=False):
    """Planar inextensible elastica by shooting: EI theta'' = -(t x F), theta(0) = 0, theta'(L) = 0;
    F = (0, -P) (dead) or P (sin theta_L, -cos theta_L) (follower, normal to the tip)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    def run(k0, F):
        def rhs(s, y):
            th, k, x, z = y
            return [k, -(np.cos(th) * F[1] - np.sin(th) * F[0]) / EI, np.cos(th), np.sin(th)]
        return solve_ivp(rhs, (0, L), [0.0, k0, 0.0, 0.0], rtol=1e-12, atol=1e-12).y[:, -1]

    thL = 0.0
    for _ in range(200):
        F = (P * np.sin(thL), -P * np.cos(thL)) if follower else (0.0, -P)
        k0 = brentq(lambda k: run(k, F)[1], -5 * P * L / EI, 0.0, xtol=1e-14)
        y = run(k0, F)
        if abs(y[0] - thL) < 1e-12 or not follower:
            break
        thL = y[0]
    return y[2], y[3]


@pytest.mark.parametrize("follower", [False, True])
def test_tip_force_matches_shooting_solution_of_the_elastica(follower):
    x_ref, z_ref = _elastica_tip(50.0, follower=follower)
    r = _solve(cantilever(40, loads=[tip_load((0, 0, -50.0), follower=follower)]), load_steps=4)
    p = r.kin.p[-1]
    # extension stiffness 1e6 N adds ~5e-5 m of stretch: within the tolerance
    assert p[2] == pytest.approx(z_ref, rel=1e-3)
    assert p[0] == pytest.approx(x_ref, rel=1e-3)


def test_follower_and_dead_tip_forces_differ():
    dead = _solve(cantilever(20, loads=[tip_load((0, 0, -50.0))]), load_steps=2)
    fol = _solve(cantilever(20, loads=[tip_load((0, 0, -50.0), follower=True)]), load_steps=2)
    # by as much as the two elasticas do (shooting: -0.30172 m dead, -0.32064 m follower)
    z_dead, z_fol = _elastica_tip(50.0)[1], _elastica_tip(50.0, follower=True)[1]
    assert dead.kin.p[-1][2] == pytest.approx(z_dead, rel=2e-3)  # 20 elements: 5e-4, 6e-4
    assert fol.kin.p[-1][2] == pytest.approx(z_fol, rel=2e-3)
    assert fol.kin.p[-1][2] - dead.kin.p[-1][2] == pytest.approx(z_fol - z_dead, rel=0.02)  # 0.2 %


def test_small_uniform_gravity_load_matches_euler_bernoulli():
    g = 0.981  # q = m g = 0.0981 N/m, tiny against EI: linear regime
    case = cantilever(20)
    case = dataclasses.replace(case, structure=dataclasses.replace(case.structure, gravity=(0.0, 0.0, -g)))
    r = _solve(case)
    assert r.kin.p[-1][2] == pytest.approx(-0.1 * g / (8 * 50.0), rel=2e-3)  # q L^4 / 8 EI


def test_coupled_stiffness_couples_bending_and_twist():
    Kc = np.diag([1e6, 80.0, 50.0, 1.25e3])
    Kc[1, 2] = Kc[2, 1] = 30.0  # bend-twist coupling
    sec = dataclasses.replace(TABLE1, stiffness=Kc)
    r = _solve(cantilever(10, section=sec, loads=[tip_load((0, 0, 1.0))]))
    # linear regime: the bending moment P (L - s) and no torque give [kx, ky] = K^-1 [0, -P (L - s)]
    s = (np.arange(10) + 0.5) * 0.1  # element middles
    det = 80.0 * 50.0 - 30.0**2
    np.testing.assert_allclose(r.eps[2::4], -80.0 / det * (1.0 - s), rtol=1e-3)
    np.testing.assert_allclose(r.eps[1::4], 30.0 / det * (1.0 - s), rtol=1e-3)
    r0 = _solve(cantilever(10, loads=[tip_load((0, 0, 1.0))]))
    assert np.all(np.abs(r0.eps[1::4]) < 1e-10)


def test_initial_strain_defines_the_unloaded_shape():
    # a pre-curved member with no load stays in its initial arc, and the static solution is eps = eps0
    case = cantilever(8, initial_strain=(0.0, 0.0, 0.5, 0.0))
    r = _solve(case)
    np.testing.assert_allclose(r.eps, np.tile([0, 0, 0.5, 0], 8), atol=1e-12)
    np.testing.assert_allclose(r.kin.p[-1], [np.sin(0.5) / 0.5, 0, -(1 - np.cos(0.5)) / 0.5], atol=1e-12)


def test_mass_matrix_carries_total_mass_and_rigid_rotary_inertia():
    # translating every h rigidly gives m L; spinning a free 6 m beam about B_z gives m L^3 / 12 exactly,
    # since h is linear in s and the paper's linear interpolation integrates it exactly
    case = cantilever(12, length=3.0)
    st = case.structure
    free = dataclasses.replace(st, members=st.members + (dataclasses.replace(st.members[0], name="left", sweep=np.pi),),
                               boundary="free")
    asm = stc.assemble(dataclasses.replace(case, structure=free))
    k = stc.kinematics(asm, asm.eps0, np.zeros(asm.n_eps))
    Jb = stc.body_jacobian(k)
    Mbb = Jb.T @ (asm.M_h @ Jb)
    assert Mbb[0, 0] == pytest.approx(0.1 * 6.0, rel=1e-12)
    assert Mbb[5, 5] == pytest.approx(0.1 * 6.0**3 / 12 + 6.0 * 1.25e-4, rel=1e-12)  # + edge rotary inertia
    assert Mbb[3, 3] == pytest.approx(6.0 * 1.3e-4, rel=1e-12)  # torsion about the beam axis
