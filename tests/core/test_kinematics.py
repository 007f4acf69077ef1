"""Exact kinematics from strains (Eq. 4) and the Jacobians of Eq. 5-6 against finite differences."""
import numpy as np
import pytest

from strainbeam_ros.core import kinematics as K
from strainbeam_ros.core import lie


def _root(sweep=0.2, dihedral=0.1, pitch=0.05, pos=(0.1, 0.2, 0.3)):
    G = np.eye(4)
    G[:3, :3] = lie.rotation_matrix(sweep, dihedral, pitch)
    G[:3, 3] = pos
    return G


def test_constant_curvature_is_a_circular_arc():
    L, n, kappa = 2.0, 7, 0.9
    ch = K.Chain.build(L, n, np.eye(4))
    eps = np.tile([0.0, 0.0, kappa, 0.0], n)
    st = K.evaluate(ch, eps)
    s = np.arange(2 * n + 1) * L / (2 * n)
    # bending about w_y: w_x turns toward -w_z
    np.testing.assert_allclose(st.p[:, 0], np.sin(kappa * s) / kappa, atol=1e-13)
    np.testing.assert_allclose(st.p[:, 2], -(1 - np.cos(kappa * s)) / kappa, atol=1e-13)
    np.testing.assert_allclose(st.p[:, 1], 0.0, atol=1e-13)


def test_twist_and_extension():
    L, n = 1.5, 5
    ch = K.Chain.build(L, n, np.eye(4))
    eps = np.tile([0.01, 0.7, 0.0, 0.0], n)
    st = K.evaluate(ch, eps)
    np.testing.assert_allclose(st.p[-1], [L * 1.01, 0, 0], atol=1e-13)
    ang = 0.7 * L
    np.testing.assert_allclose(st.R[-1][:, 1], [0, np.cos(ang), np.sin(ang)], atol=1e-13)


def _van_loan(A, B, order):
    """Oracle: exp(A) and the first/second derivative of exp(A + tB) at t = 0 from the block-triangular
    (Van Loan) identity, by scipy's expm of the 8x8 / 12x12 block matrix."""
    import scipy.linalg as sla
    if order == 1:
        big = np.zeros((8, 8))
        big[0:4, 0:4] = big[4:8, 4:8] = A
        big[0:4, 4:8] = B
        E = sla.expm(big)
        return E[0:4, 0:4], E[0:4, 4:8]
    big = np.zeros((12, 12))
    for i in range(3):
        big[4 * i:4 * i + 4, 4 * i:4 * i + 4] = A
    big[0:4, 4:8] = big[4:8, 8:12] = B
    E = sla.expm(big)
    return E[0:4, 0:4], E[0:4, 4:8], 2.0 * E[0:4, 8:12]


def test_closed_form_exp_and_left_jacobian_match_block_exponential():
    from strainbeam_ros.core.step import se3
    rng = np.random.default_rng(3)
    E = np.empty((4, 4))
    J = np.empty((6, 6))
    for scale in (1e-5, 3e-3, 0.4, 2.5):
        for _ in range(4):
            x = rng.normal(size=6) * scale
            se3.exp_left_jacobian(x, E, J, np.empty((10, 3, 3)))
            np.testing.assert_allclose(E, _van_loan(lie.hat(x), np.zeros((4, 4)), 1)[0], atol=1e-13)
            for c in range(6):
                dx = np.zeros(6)
                dx[c] = 1.0
                _, dE = _van_loan(lie.hat(x), lie.hat(dx), 1)
                np.testing.assert_allclose(lie.vee(dE @ lie.se3_inv(E)), J[:, c], atol=1e-12)


def test_twist_rate_recursion_matches_second_derivative_of_the_exponential():
    """D(J_l(x) y)[y] = (E'' E^-1 - (E' E^-1)^2)^vee for E(t) = exp((x + t y)^): the J_dot eps_dot term."""
    from strainbeam_ros.core.step import se3
    rng = np.random.default_rng(5)
    f = np.empty(6)
    for scale in (1e-4, 0.05, 0.8, 2.0):
        for _ in range(4):
            x = rng.normal(size=6) * scale
            y = rng.normal(size=6) * 0.3
            se3.jl_rate(x, y, f)
            E0, E1, E2 = _van_loan(lie.hat(x), lie.hat(y), 2)
            W = E1 @ lie.se3_inv(E0)
            ref = lie.vee(E2 @ lie.se3_inv(E0) - W @ W)
            np.testing.assert_allclose(f, ref, rtol=1e-10, atol=1e-13 * max(1.0, np.abs(ref).max()))


@pytest.fixture
def random_chain():
    rng = np.random.default_rng(0)
    ch = K.Chain.build(2.0, 5, _root(), extra_s=[0.77, 2.0, 0.0])
    return ch, rng.normal(size=20) * 0.3, rng.normal(size=20)


def test_jacobians_match_central_differences(random_chain):
    ch, eps, _ = random_chain
    st = K.evaluate(ch, eps)
    J_h, J_theta, J_p = st.dense()
    d = 1e-6
    for i in range(eps.size):
        e = np.zeros(eps.size)
        e[i] = d
        sp, sm = K.evaluate(ch, eps + e), K.evaluate(ch, eps - e)
        dh = (K.h_vector(sp.G) - K.h_vector(sm.G)) / (2 * d)
        np.testing.assert_allclose(J_h[:, :, i], dh, atol=1e-8)  # J_he
        np.testing.assert_allclose(J_p[:, :, i], dh[:, 0:3], atol=1e-8)  # J_pe
        # J_theta_e: the rotation increment dR R^T, as a vector
        dR = (sp.R - sm.R) / (2 * d)
        W = dR @ np.swapaxes(st.R, 1, 2)
        np.testing.assert_allclose(J_theta[:, :, i], np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], 1),
                                   atol=1e-8)


def test_jdot_eps_dot_matches_second_difference(random_chain):
    ch, eps, ed = random_chain
    st = K.evaluate(ch, eps, ed)
    h0 = K.h_vector(st.G)

    def second(t):
        return (K.h_vector(K.evaluate(ch, eps + t * ed).G) - 2 * h0 + K.h_vector(K.evaluate(ch, eps - t * ed).G)) / t**2

    # Richardson extrapolation removes the O(t^2) error of the second difference
    fd = (4 * second(5e-4) - second(1e-3)) / 3
    np.testing.assert_allclose(K.h_vector(st.G_ddot), fd, atol=2e-7 * np.abs(fd).max())
    # and the velocity of h is J_he eps_dot
    np.testing.assert_allclose(st.dense()[0] @ ed, K.h_rates(st.G, st.V), atol=1e-12)


def test_factored_jacobian_products_equal_the_dense_ones(random_chain):
    ch, eps, ed = random_chain
    st = K.evaluate(ch, eps)
    J_h = st.dense()[0]
    nn = ch.n_nodes
    # J x by twist prefix sums
    np.testing.assert_allclose(K.h_rates(st.G, st.twists(ed)), J_h @ ed, atol=1e-12)
    # J^T f by wrench suffix sums (nodes only, as the mass and loads use them)
    f = np.random.default_rng(5).normal(size=(nn, 12))
    Q = st.generalized(K.h_wrench(st.G[:nn], f))
    np.testing.assert_allclose(Q, np.einsum("kin,ki->n", J_h[:nn], f), atol=1e-11)
