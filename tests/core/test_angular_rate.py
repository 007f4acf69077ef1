"""Angular velocity and acceleration of the beam's frames against finite differences of the frames
themselves: omega from R_dot R^T, omega_dot from the skew part of R_ddot R^T (the omega^2 part is
symmetric), along eps(t) = eps + t eps_dot.  Also an exactly rotating frame, and the strips'
motion the aerodynamics sees (body rate included)."""
import numpy as np
import pytest
from scipy.linalg import expm

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import kinematics as kin
from strainbeam_ros.core import structure as stc
from strainbeam_ros.core.aero.strips import AeroModel


def _axial(S):
    """(K, 3, 3) -> (K, 3): the axial vector of the skew part."""
    A = 0.5 * (S - np.swapaxes(S, 1, 2))
    return np.stack([A[:, 2, 1], A[:, 0, 2], A[:, 1, 0]], axis=1)


def _hat(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@pytest.fixture(scope="module")
def wing():
    c = load_case(resolve_case_path("hale_wing_aero"), ["structure.members.0.elements=4",
                                                         "structure.members.0.root.sweep=0.2",
                                                         "structure.members.0.root.dihedral=0.1"])
    asm = stc.assemble(c)
    rng = np.random.default_rng(5)
    eps = asm.eps0 + 0.05 * rng.normal(size=asm.n_eps)
    eps_dot = 0.3 * rng.normal(size=asm.n_eps)
    return c, asm, eps, eps_dot


def test_angular_rate_of_an_exactly_rotating_frame():
    rng = np.random.default_rng(1)
    w = rng.normal(size=(6, 3))
    R0 = np.stack([expm(_hat(rng.normal(size=3))) for _ in range(6)])
    R = np.stack([expm(0.3 * _hat(wk)) @ r for wk, r in zip(w, R0)])  # R(t) = exp(t [w]) R0 at t = 0.3
    Rdot = np.stack([_hat(wk) @ r for wk, r in zip(w, R)])
    # axis_rates rows are the axis derivatives w_a_dot, i.e. the columns of R_dot
    np.testing.assert_allclose(kin.angular_rate(R, np.swapaxes(Rdot, 1, 2)), w, atol=1e-13)


def test_node_angular_velocity_and_acceleration_match_differences_of_the_frames(wing):
    _, asm, eps, eps_dot = wing
    k = stc.kinematics(asm, eps, eps_dot)
    R = k.G[:, :3, :3]
    h = 1e-4
    Rp = stc.kinematics(asm, eps + h * eps_dot).G[:, :3, :3]
    Rm = stc.kinematics(asm, eps - h * eps_dot).G[:, :3, :3]
    Rdot = (Rp - Rm) / (2 * h)
    Rddot = (Rp - 2 * R + Rm) / h**2
    om_fd = _axial(Rdot @ np.swapaxes(R, 1, 2))
    omd_fd = _axial(Rddot @ np.swapaxes(R, 1, 2))
    hd = k.h_dot_rel.reshape(-1, 4, 3)
    hdd = k.h_ddot_rel.reshape(-1, 4, 3)
    om = kin.angular_rate(R, hd[:, 1:4])
    omd = kin.angular_rate(R, hdd[:, 1:4])
    assert np.abs(om_fd[1:]).min(axis=0).max() > 0.01  # the frames do turn
    np.testing.assert_allclose(om, om_fd, atol=1e-6 * np.abs(om_fd).max())
    np.testing.assert_allclose(omd, omd_fd, atol=1e-4 * np.abs(omd_fd).max())
    # the node positions and axes (h) move as the differences say
    p_dot = (stc.kinematics(asm, eps + h * eps_dot).p - stc.kinematics(asm, eps - h * eps_dot).p) / (2 * h)
    np.testing.assert_allclose(hd[:, 0], p_dot, atol=1e-6 * np.abs(p_dot).max())
    np.testing.assert_allclose(hd[:, 1:4], np.swapaxes(Rdot, 1, 2), atol=1e-6 * np.abs(Rdot).max())


def test_chain_twists_and_strip_motion_see_the_same_angular_velocity(wing):
    c, asm, eps, eps_dot = wing
    am = AeroModel(asm, c.aero)
    k = stc.kinematics(asm, eps, eps_dot)
    h = 1e-4
    i = am.strip_node
    R = k.G[i, :3, :3]
    Rp = stc.kinematics(asm, eps + h * eps_dot).G[i, :3, :3]
    Rm = stc.kinematics(asm, eps - h * eps_dot).G[i, :3, :3]
    om_fd = _axial((Rp - Rm) / (2 * h) @ np.swapaxes(R, 1, 2))
    # with a body twist beta = (v_B, w_B): omega adds w_B, the velocity adds v_B + w_B x p
    beta = np.array([0.1, -0.2, 0.3, 0.05, -0.04, 0.03])
    m = am.strip_motion(k, beta)
    np.testing.assert_allclose(m.omega, om_fd + beta[3:6], atol=1e-6 * np.abs(om_fd).max())
    p = k.p[i]
    pd = (stc.kinematics(asm, eps + h * eps_dot).p[i] - stc.kinematics(asm, eps - h * eps_dot).p[i]) / (2 * h)
    np.testing.assert_allclose(m.v, pd + beta[0:3] + np.cross(beta[3:6], p), atol=1e-6 * np.abs(pd).max())
