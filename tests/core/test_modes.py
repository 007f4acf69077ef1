"""Linear normal modes (Eq. 18-20) against paper Tables 2 and 6 and Euler-Bernoulli theory."""
import numpy as np
import pytest

from cases import case
from strainbeam_ros.core import modal, solvers, structure as stc

TABLE2 = [12.5, 78.7, 221.0, 437.0, 731.0]
EULER_BERNOULLI = np.array([3.5160, 22.034, 61.697, 120.90, 199.86])  # (beta_n L)^2


def _flat(c, k=5):
    m = solvers.modes_of(c)
    return np.array([f for f, lab in zip(m.frequencies_hz, m.labels) if lab == "flat_bending"][:k])


def test_cantilever_flat_bending_matches_paper_table2():
    f = _flat(case("cantilever_1m"))
    np.testing.assert_allclose(f, TABLE2, rtol=0.01)


def test_cantilever_converges_toward_euler_bernoulli():
    eb = EULER_BERNOULLI / (2 * np.pi) * np.sqrt(50.0 / 0.1)
    no_rotary = "structure.sections.isotropic.inertia.flat_bending=0.0"
    f = [_flat(case("cantilever_1m", f"structure.elements={n}", no_rotary)) for n in (10, 20, 40, 80)]
    # frequencies fall monotonically with refinement (an upper-bound Ritz sequence) ...
    for coarse, fine in zip(f, f[1:]):
        assert np.all(fine < coarse)
    # ... at second order, and the Richardson limit is the Euler-Bernoulli frequency
    ratio = (f[1] - f[2]) / (f[2] - f[3])
    np.testing.assert_allclose(ratio, 4.0, rtol=0.05)
    limit = (4 * f[3] - f[2]) / 3
    np.testing.assert_allclose(limit, eb, rtol=2e-4)
    # with the flat rotary inertia of Table 1 the 80-element result stays within 0.5 % of Euler-Bernoulli
    np.testing.assert_allclose(_flat(case("cantilever_1m", "structure.elements=80")), eb, rtol=0.005)


TABLE6 = {  # (label, 10 elements, 20 elements), strain-based columns of paper Table 6
    1: ("flat_bending", 0.358, 0.357), 2: ("flat_bending", 2.27, 2.25), 3: ("torsion", 4.95, 4.94),
    4: ("edge_bending", 5.06, 5.05), 5: ("flat_bending", 6.53, 6.33), 6: ("flat_bending", 13.3, 12.5),
    7: ("torsion", 15.0, 14.9), 8: ("flat_bending", 23.2, 21.0), 9: ("torsion", 25.3, 24.9),
    10: ("edge_bending", 32.2, 31.8),
}


@pytest.mark.parametrize("elements,column", [(10, 1), (20, 2)])
def test_hale_wing_matches_paper_table6(elements, column):
    m = solvers.modes_of(case("hale_wing", f"structure.elements={elements}"), count=10)
    for i, row in TABLE6.items():
        assert m.labels[i - 1] == row[0], f"mode {i}"
        assert m.frequencies_hz[i - 1] == pytest.approx(row[column], rel=0.01), f"mode {i}"


def test_free_free_beam_drops_six_rigid_modes_and_matches_free_free_theory():
    c = case("free_beam_6m", "structure.elements=48")
    asm = stc.assemble(c)
    m = modal.normal_modes(asm)
    sym_flat = [f for f, lab, s in zip(m.frequencies_hz, m.labels, m.symmetry) if lab == "flat_bending" and s == "symmetric"]
    # free-free Euler-Bernoulli: (beta L)^2 = 22.373, 120.90 for the first two symmetric modes
    eb = np.array([22.373, 120.90]) / (2 * np.pi * 6.0**2) * np.sqrt(50.0 / 0.1)
    np.testing.assert_allclose(sym_flat[:2], eb, rtol=0.005)
    assert m.frequencies_hz[0] > 1.0  # no rigid-body (zero) mode left
    # the rigid-body eigenvalues really are zero: K annihilates rigid motion, M_BB is the 6x6 rigid inertia
    M = modal.mass_matrix(asm, asm.eps0)
    assert np.linalg.matrix_rank(M) == M.shape[0]
    # ... and that body block is the rigid 6 m rod's, written out (B origin at mid-span = the c.g.):
    # m = 0.1 kg/m x 6 m; I_x = I_t L; I_y = I_f L + m L^3 / 12; I_z = I_e L + m L^3 / 12 (Table 1)
    m, L = 0.1, 6.0
    rigid = np.diag([m * L] * 3 + [1.3e-4 * L, 5e-6 * L + m * L**3 / 12, 1.25e-4 * L + m * L**3 / 12])
    np.testing.assert_allclose(M[-6:, -6:], rigid, rtol=0, atol=1e-9)


def test_modes_about_a_deformed_state_use_the_deformed_inertia():
    c = case("cantilever_1m")
    asm = stc.assemble(c)
    und = modal.normal_modes(asm, count=6)
    eps_d = np.tile([0.0, 0.0, 1.2, 0.0], 20)  # strongly curved reference
    dfm = modal.normal_modes(asm, eps_d, count=6)
    assert not np.allclose(und.frequencies_hz, dfm.frequencies_hz, rtol=1e-3)
    # the stiffness is the same; only M changes: Rayleigh quotients reproduce the frequencies
    M = modal.mass_matrix(asm, eps_d)
    for k in range(6):
        phi = dfm.shapes[:, k]
        w2 = phi @ asm.K @ phi / (phi @ M @ phi)
        assert np.sqrt(w2) / (2 * np.pi) == pytest.approx(dfm.frequencies_hz[k], rel=1e-8)
