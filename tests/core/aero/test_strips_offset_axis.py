"""Strip loads through `AeroModel` with the reference axis off the midchord (35 % chord), against
Theodorsen's thin-airfoil formulas written out here (quasi-steady circulation, plus the Peters
inflow lam0 taken off the three-quarter-chord downwash).

Every shipped case has the axis at 50 % chord, where the offset terms of Eq. 13-15 vanish; here
the strips get a prescribed small pitch, plunge and their rates and accelerations (a different
motion per strip), and lift, moment about the axis, the inflow equation's drive and the lumped
nodal loads are checked."""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import structure as stc
from strainbeam_ros.core.aero.strips import AeroModel, StripMotion


X_EA = 0.35  # reference axis, chord fraction from the leading edge


def theodorsen(rho, b, a, U, hd, hdd, al, ald, aldd, lam0):
    """Lift (up) and moment about the axis b*a aft of the midchord (nose-up), h positive DOWN,
    circulation from the three-quarter-chord downwash Q less the induced inflow lam0
    (Theodorsen 1935 with C = 1; Peters & Johnson 1994 for lam0)."""
    Q = U * al + hd + b * (0.5 - a) * ald
    Qdot = U * ald + hdd + b * (0.5 - a) * aldd
    circ = 2 * np.pi * rho * U * b * (Q - lam0)
    L = np.pi * rho * b * b * (hdd + U * ald - b * a * aldd) + circ
    M = (np.pi * rho * b * b * (b * a * hdd - U * b * (0.5 - a) * ald - b * b * (0.125 + a * a) * aldd)
         + b * (a + 0.5) * circ)
    return L, M, Qdot


@pytest.fixture(scope="module")
def model():
    c = load_case(resolve_case_path("hale_wing_aero"), [f"aero.reference_axis={X_EA}", "structure.members.0.elements=4"])
    asm = stc.assemble(c)
    return c, AeroModel(asm, c.aero)


def _motion(n, al, hd, hdd, ald, aldd):
    """Strips at pitch al (nose-up, about B_x), plunging at hd (down), in B with the air along -B_y."""
    z = np.zeros(n)
    w_x = np.tile([1.0, 0.0, 0.0], (n, 1))
    w_y = np.stack([z, np.cos(al), np.sin(al)], axis=1)
    w_z = np.stack([z, -np.sin(al), np.cos(al)], axis=1)
    R = np.stack([w_x, w_y, w_z], axis=2)  # columns w_x, w_y, w_z
    p = np.stack([np.arange(n) + 0.5, z, z], axis=1)
    return StripMotion(R=R, p=p, v=np.stack([z, z, -hd], axis=1), omega=ald[:, None] * w_x,
                       acc=np.stack([z, z, -hdd], axis=1), omega_dot=aldd[:, None] * w_x)


@pytest.mark.parametrize("with_inflow", [False, True])
def test_lift_moment_and_inflow_drive_about_a_35_percent_axis_match_theodorsen(model, with_inflow):
    c, am = model
    n = am.n_strips
    U, rho, b = c.aero.speed, c.aero.density, 0.5 * c.aero.chord
    a = 2 * X_EA - 1  # -0.3
    eps = 1e-5
    rng = np.random.default_rng(3)
    hd, hdd, al, ald, aldd = (eps * rng.normal(size=(5, n)) * np.array([U, U * U / b, 1, U / b, U * U / b**2])[:, None])
    lam = np.zeros((n, am.N))
    lam0 = np.zeros(n)
    if with_inflow:
        lam0 = eps * U * rng.normal(size=n)
        # any lam with 1/2 b^T lam = lam0 (Peters' induced flow at the 3/4 chord)
        lam = (2 * lam0 / (am.b_vec @ am.b_vec))[:, None] * am.b_vec[None, :]
    ev = am.loads(_motion(n, al, hd, hdd, ald, aldd), lam.reshape(-1), 0.0, np.eye(3))
    L, M, Qdot = theodorsen(rho, b, a, U, hd, hdd, al, ald, aldd, lam0)
    scale = np.pi * rho * U * U * b * eps
    # lift along B_z, moment about B_x (the axis), per unit span; the differences are O(eps^2)
    np.testing.assert_allclose(ev.strip_forces[:, 2], L, rtol=0, atol=1e-3 * scale)
    np.testing.assert_allclose(ev.strip_moments[:, 0], M, rtol=0, atol=1e-3 * scale * b)
    assert np.all(np.abs(L) > 0.1 * scale)  # the check is not vacuous
    # drag is second order, moments about B_y, B_z vanish
    assert np.abs(ev.strip_forces[:, 1]).max() < 1e-3 * scale
    assert np.abs(ev.strip_moments[:, 1:]).max() < 1e-12
    # Eq. 14's drive: with lam_dot = 0 the inflow rows are (U/b) lam - c dQ/dt
    r = ev.inflow_residual.reshape(n, am.N)
    expect = (U / b) * lam - Qdot[:, None] * am.c_vec[None, :]
    np.testing.assert_allclose(r, expect, rtol=0, atol=1e-3 * eps * U * U / b * np.abs(am.c_vec).max())


def test_lumped_nodal_loads_carry_the_strip_loads(model):
    c, am = model
    n = am.n_strips
    U, b = c.aero.speed, 0.5 * c.aero.chord
    al = np.full(n, 0.01)
    z = np.zeros(n)
    ev = am.loads(_motion(n, al, z, z, z, z), np.zeros(n * am.N), 0.0, np.eye(3))
    ds = am.strip_length
    np.testing.assert_allclose(ev.node_forces.sum(axis=0), (ev.strip_forces * ds[:, None]).sum(axis=0), rtol=1e-12)
    np.testing.assert_allclose(ev.node_moments.sum(axis=0), (ev.strip_moments * ds[:, None]).sum(axis=0), rtol=1e-12)
    # steady pitch about a 35 % axis: lift 2 pi rho U^2 b alpha, nose-up moment b (a + 1/2) L
    L = 2 * np.pi * c.aero.density * U * U * b * 0.01
    assert ev.strip_forces[:, 2] == pytest.approx(np.full(n, L), rel=1e-4)
    assert ev.strip_moments[:, 0] == pytest.approx(np.full(n, b * (2 * X_EA - 1 + 0.5) * L), rel=1e-4)
