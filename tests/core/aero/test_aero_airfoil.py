"""Thin-airfoil strip loads (paper Eq. 13, 15) and Theodorsen flap terms (NACA 496)."""
import numpy as np
import pytest
from scipy.integrate import quad

from strainbeam_ros.core.aero.airfoil import (downwash, downwash_rate, flap_downwash, flap_loads, midchord_loads,
                                              theodorsen_flap_coefficients, to_reference_axis)
from strainbeam_ros.core.aero.peters import peters_lift_deficiency

RHO, B = 1.1, 0.5


def theodorsen_loads(rho, b, a, U, hd, hdd, al, ald, aldd, C=1.0):
    """Theodorsen lift (up) and moment about the axis b*a aft of midchord (nose-up), h positive DOWN."""
    Q = U * al + hd + b * (0.5 - a) * ald
    L = np.pi * rho * b * b * (hdd + U * ald - b * a * aldd) + 2 * np.pi * rho * U * b * C * Q
    M = (np.pi * rho * b * b * (b * a * hdd - U * b * (0.5 - a) * ald - b * b * (0.125 + a * a) * aldd)
         + 2 * np.pi * rho * U * b * b * (a + 0.5) * C * Q)
    return L, M


def airfoil_frame_kinematics(U, hd, hdd, al):
    """Exact a0-frame velocity/acceleration components of the reference point: flight at U
    (forward), plunge h positive down, pitch al nose-up; a0y = (cos al, sin al), a0z = (-sin al, cos al)."""
    V = np.array([U, -hd])  # (forward, up)
    acc = np.array([0.0, -hdd])
    ey = np.array([np.cos(al), np.sin(al)])
    ez = np.array([-np.sin(al), np.cos(al)])
    return V @ ey, V @ ez, acc @ ez  # ydot, zdot, zddot (acceleration component on a0z)


@pytest.mark.parametrize("a", [-0.4, 0.0, 0.3])
def test_eq13_reduces_to_theodorsen_quasi_steady_at_small_angles(a):
    rng = np.random.default_rng(7)
    U, eps = 30.0, 1e-5
    for _ in range(5):
        hd, hdd, al, ald, aldd = eps * rng.normal(size=5) * np.array([U, U * U / B, 1, U / B, U * U / B ** 2])
        yd, zd, zdd = airfoil_frame_kinematics(U, hd, hdd, al)
        d = B * a  # midchord in front of the axis = Theodorsen's b a
        l, m, dd = midchord_loads(RHO, B, d, yd, zd, ald, zdd, aldd, 0.0)
        l_ra, m_ra, d_ra = to_reference_axis(l, m, dd, d)
        L, M = theodorsen_loads(RHO, B, a, U, hd, hdd, al, ald, aldd)
        scale = np.pi * RHO * U * U * B * eps
        assert abs(l_ra - L) < 1e-3 * scale
        assert abs(m_ra - M) < 1e-3 * scale * B
        assert d_ra <= 0.0 and abs(d_ra) < 1e-3 * scale


def test_eq13_with_peters_inflow_gives_theodorsen_with_C_peters():
    """Harmonic motion (complex amplitudes, ydot = U): lam0 = (1 - C_p) w in Eq. 13 must give
    Theodorsen's lift/moment with C = C_p; this fixes the sign of lam0 relative to w."""
    U, k, a = 25.0, 0.3, -0.2
    om = k * U / B
    h0, al0 = 0.01 * B, 0.02 * np.exp(0.7j)  # h down, alpha nose-up
    hd, hdd = 1j * om * h0, -om * om * h0
    ald, aldd = 1j * om * al0, -om * om * al0
    zd, zdd = -hd - U * al0, -hdd  # linearised airfoil_frame_kinematics
    d = B * a
    Cp = peters_lift_deficiency(k, 6)
    w = downwash(B, d, zd, ald)
    l, m, dd = midchord_loads(RHO, B, d, U, zd, ald, zdd, aldd, (1 - Cp) * w)
    l_ra, m_ra, _ = to_reference_axis(l, m, dd, d)
    L, M = theodorsen_loads(RHO, B, a, U, hd, hdd, al0, ald, aldd, C=Cp)
    assert abs(l_ra - L) < 1e-12 * abs(L) + 1e-12
    assert abs(m_ra - M) < 1e-12 * abs(M) + 1e-12


def test_downwash_rate_includes_frame_rate_term():
    """d/dt of downwash(zdot(t), alphadot(t)) along an exact large-angle trajectory equals downwash_rate(...)
    with zddot = acceleration component on a0z (Eq. 13 reading); dropping ydot*alphadot would fail."""
    U, d = 20.0, 0.1
    h = lambda t: 0.3 * np.sin(3 * t)
    al = lambda t: 0.4 * np.sin(2 * t + 0.3)
    deriv = lambda f, t, e=1e-5: (f(t + e) - f(t - e)) / (2 * e)

    def state(t):
        hd, hdd = deriv(h, t), deriv(lambda s: deriv(h, s), t, 1e-4)
        return airfoil_frame_kinematics(U, hd, hdd, al(t)), deriv(al, t), deriv(lambda s: deriv(al, s), t, 1e-4)

    for t in (0.2, 0.9, 1.7):
        (yd, zd, zdd), ald, aldd = state(t)
        w_of_t = lambda s: downwash(B, d, state(s)[0][1], state(s)[1])
        num = deriv(w_of_t, t, 1e-4)
        ana = downwash_rate(B, d, yd, zdd, ald, aldd)
        assert ana == pytest.approx(num, rel=1e-5, abs=1e-5)
        assert abs(num - (-zdd + (0.5 * B - d) * aldd)) > 1.0  # the frame-rate term is not small here


def test_drag_is_the_square_form_and_finite_at_zero_speed():
    rng = np.random.default_rng(1)
    zd, ad, l0, d, zdd, add = rng.normal(size=(6, 10))
    _, _, dd = midchord_loads(RHO, B, d, 0.0, zd, ad, zdd, add, l0)
    np.testing.assert_allclose(dd, -2 * np.pi * RHO * B * (zd + d * ad + l0) ** 2)
    l, m, _ = midchord_loads(RHO, B, d, 0.0, zd, ad, zdd, add, l0)
    np.testing.assert_allclose(l, np.pi * RHO * B * B * (-zdd - d * add))  # ydot = 0: only apparent mass
    np.testing.assert_allclose(m, np.pi * RHO * B * B * (-B * B / 8 * add))  # and its pitch-inertia moment


def test_reference_axis_transfer_eq15():
    l, m, dd = to_reference_axis(2.0, 0.5, -0.1, 0.25)
    assert (l, m, dd) == (2.0, 0.5 + 0.25 * 2.0, -0.1)


def thin_airfoil_flap_cl_slope(xh):
    """dCl/ddelta from thin-airfoil theory by quadrature: camber slope dz/dx = -delta aft of the hinge,
    x = c/2 (1 - cos th); Cl = 2 pi (alpha - alpha_L0), alpha_L0 = -(1/pi) int dz/dx (cos th - 1) dth."""
    th_h = np.arccos(1 - 2 * xh)
    alpha_L0 = -(1 / np.pi) * quad(lambda th: -1.0 * (np.cos(th) - 1), th_h, np.pi)[0]
    return -2 * np.pi * alpha_L0


@pytest.mark.parametrize("xh", [0.5, 0.6, 0.7, 0.75, 0.8, 0.9])
def test_flap_steady_lift_and_moment_closed_forms(xh):
    U = 40.0
    q_c = 0.5 * RHO * U * U * 2 * B
    dl, dm = flap_loads(RHO, B, U, 1.0, 0.0, 0.0, xh)
    e = 2 * xh - 1
    th_h = np.arccos(-e)  # thin-airfoil angle of the hinge, cos th_h = 1 - 2 x_h = -e
    closed = 2 * (np.pi - th_h + np.sin(th_h))
    assert closed == pytest.approx(2 * (np.arccos(e) + np.sqrt(1 - e * e)), rel=1e-12)
    assert dl / q_c == pytest.approx(closed, rel=1e-12)
    assert dl / q_c == pytest.approx(thin_airfoil_flap_cl_slope(xh), rel=1e-8)
    # thin airfoil: Cm_c/4 = -(1+e)/2 sin th_h per rad; about midchord add Cl/4
    cm_mc = -(1 + e) / 2 * np.sin(th_h) + closed / 4
    assert dm / (q_c * 2 * B) == pytest.approx(cm_mc, rel=1e-10)


def test_quarter_chord_flap_value():
    U = 10.0
    dl, _ = flap_loads(RHO, B, U, 1.0, 0.0, 0.0, 0.75)
    # 25 % chord flap: 2 (pi/3 + sqrt(3)/2) = 3.82644 per rad (flap effectiveness tau = 0.609)
    assert dl / (RHO * U * U * B) == pytest.approx(2 * (np.pi / 3 + np.sqrt(3) / 2), rel=1e-12)
    assert dl / (RHO * U * U * B) == pytest.approx(3.82644, abs=1e-5)


def test_flap_hinged_at_leading_edge_is_pitch_about_the_leading_edge():
    """x_h = 0: the 'flap' is the whole airfoil rotating about its LE, so Theodorsen's flap terms must
    equal Eq. 13 for pitch about an axis at the LE (d = -b, zdot = -U alpha, zddot = 0), lam0 = 0."""
    U = 15.0
    rng = np.random.default_rng(5)
    for de, ded, dedd in rng.normal(size=(4, 3)) * np.array([0.01, 0.1, 1.0]):
        dl, dm = flap_loads(RHO, B, U, de, ded, dedd, 0.0)
        l, m, _ = midchord_loads(RHO, B, -B, U, -U * de, ded, 0.0, dedd, 0.0)
        assert dl == pytest.approx(l, rel=1e-10, abs=1e-12)
        assert dm == pytest.approx(m, rel=1e-10, abs=1e-12)


def test_flap_at_trailing_edge_vanishes_and_split_of_circulatory_part():
    dl, dm = flap_loads(RHO, B, 20.0, 0.1, 0.5, 3.0, 1.0)
    assert abs(dl) < 1e-12 and abs(dm) < 1e-12
    U, args = 20.0, (0.05, 0.4, 2.0)
    full = flap_loads(RHO, B, U, *args, 0.75)
    nc = flap_loads(RHO, B, U, *args, 0.75, lift_deficiency=0.0)
    Q = flap_downwash(B, U, args[0], args[1], 0.75)
    assert full[0] == pytest.approx(nc[0] + 2 * np.pi * RHO * U * B * Q, rel=1e-12)
    assert full[1] == pytest.approx(nc[1] + np.pi * RHO * U * B * B * Q, rel=1e-12)


def test_flap_coefficients_known_values():
    T = theodorsen_flap_coefficients(0.5)  # hinge at midchord, e = 0
    assert T["T10"] == pytest.approx(1 + np.pi / 2)
    assert T["T4"] == pytest.approx(-np.pi / 2)
    assert T["T1"] == pytest.approx(-2 / 3)
    # the remaining NACA 496 expressions evaluated by hand at e = 0 (sqrt = 1, acos = pi/2)
    assert T["T3"] == pytest.approx(-np.pi ** 2 / 32 - 0.5)
    assert T["T5"] == pytest.approx(-1 - np.pi ** 2 / 4)
    assert T["T7"] == pytest.approx(-np.pi / 16)
    assert T["T8"] == pytest.approx(-1 / 3)
    assert T["T11"] == pytest.approx(np.pi / 2 + 2)
    assert T["T12"] == pytest.approx(2 - np.pi / 2)
    # and at e = 1/2 (25 % flap): sqrt = sqrt(3)/2, acos = pi/3
    T = theodorsen_flap_coefficients(0.75)
    r3 = np.sqrt(3)
    assert T["T1"] == pytest.approx(-r3 / 2 * 2.25 / 3 + np.pi / 6)
    assert T["T7"] == pytest.approx(-0.375 * np.pi / 3 + r3 / 32 * 7.5)
    assert T["T8"] == pytest.approx(-r3 / 4 + np.pi / 6)
    assert T["T11"] == pytest.approx(0.75 * r3)
    with pytest.raises(ValueError):
        theodorsen_flap_coefficients(1.2)
