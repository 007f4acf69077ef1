"""Virtual strain gauges: surface strain, element lookup and the signal chain."""
import math

import numpy as np
import pytest

from strainbeam_ros.core import sensors as S
from strainbeam_ros.core.sensors import GaugeBank, GaugeSpec


def _g(name="g", direction="axial", y=0.0, z=0.0, **kw):
    return GaugeSpec(name=name, member=0, s=0.0, y=y, z=z, direction=direction, **kw)


def _run(specs, times, values):
    """Drive a bank; values(t) -> (n,). Returns readings (T, n), valid (T, n)."""
    state = GaugeBank.init_state(specs, times[0])
    R, V = [], []
    for t in times:
        state, r, v = GaugeBank.update(specs, state, t, values(t))
        R.append(r)
        V.append(v)
    return np.array(R), np.array(V)


# ---- surface strain -------------------------------------------------------

def test_flat_bending_gauge_at_plus_z_reads_z_kappa_y():
    ky = 0.37
    assert S.surface_strain([0, 0, ky, 0], 0.0, 0.01, "axial") == pytest.approx(0.01 * ky, rel=1e-15)
    assert S.surface_strain([0, 0, ky, 0], 0.0, -0.01, "axial") == pytest.approx(-0.01 * ky, rel=1e-15)
    # extension adds, edge bending does not act at y = 0
    assert S.surface_strain([1e-3, 0, ky, 5.0], 0.0, 0.01, "axial") == pytest.approx(1e-3 + 0.01 * ky, rel=1e-14)


def test_edge_bending_compresses_plus_y():
    kz = 0.5
    assert S.surface_strain([0, 0, 0, kz], 0.02, 0.0, "axial") == pytest.approx(-0.02 * kz, rel=1e-15)
    assert S.surface_strain([0, 0, 0, kz], -0.02, 0.0, "axial") == pytest.approx(0.02 * kz, rel=1e-15)


def test_twist_reads_plus_minus_half_gamma_on_45_gauges():
    kx, y, z = 0.8, 0.03, 0.04  # r = 0.05
    gamma = kx * 0.05
    eps = [0, kx, 0, 0]
    assert S.surface_strain(eps, y, z, "+45") == pytest.approx(gamma / 2, rel=1e-14)
    assert S.surface_strain(eps, y, z, "-45") == pytest.approx(-gamma / 2, rel=1e-14)
    assert S.surface_strain(eps, y, z, "axial") == 0.0


def test_45_gauge_sees_axial_strain_with_poisson():
    e, nu = 2e-3, 0.3
    for d in ("+45", "-45"):
        assert S.surface_strain([e, 0, 0, 0], 0.0, 0.01, d, nu) == pytest.approx(e * (1 - nu) / 2, rel=1e-14)


def test_surface_strain_is_vectorized():
    eps = np.array([[1e-3, 0.2, 0.3, 0.4], [0.0, -0.1, 0.5, 0.0], [2e-3, 0.0, 0.0, 1.0]])
    y, z = np.array([0.01, 0.0, -0.02]), np.array([0.02, 0.03, 0.01])
    dirs, nu = ["+45", "-45", "axial"], np.array([0.3, 0.25, 0.3])
    out = S.surface_strain(eps, y, z, dirs, nu)
    assert out.shape == (3,)
    for i in range(3):
        assert out[i] == pytest.approx(S.surface_strain(eps[i], y[i], z[i], dirs[i], nu[i]), rel=1e-15)


def test_bad_direction_rejected():
    with pytest.raises(ValueError):
        S.surface_strain([0, 0, 0, 0], 0, 0, "45")
    with pytest.raises(ValueError):
        _g(direction="diag")


# ---- element lookup -------------------------------------------------------

def test_element_lookup_takes_root_side_at_boundaries():
    L, n = 1.0, 10
    assert S.element_at(0.0, L, n) == 0
    assert S.element_at(0.05, L, n) == 0
    assert S.element_at(0.1, L, n) == 0  # boundary 0|1 -> root side
    assert S.element_at(0.1000001, L, n) == 1
    for k in range(1, n + 1):  # every boundary, as floating point produces it
        assert S.element_at(k * (L / n), L, n) == k - 1
        assert S.element_at(k / n * L, L, n) == k - 1
    assert S.element_at(L, L, n) == n - 1
    np.testing.assert_array_equal(S.element_at(np.array([0.0, 0.3, 0.35, 1.0]), L, n), [0, 2, 3, 9])
    with pytest.raises(ValueError):
        S.element_at(1.01, L, n)


def test_true_readings_pick_the_element_and_member():
    eps0 = np.zeros(4 * 3)
    eps0.reshape(3, 4)[:, 2] = [1.0, 2.0, 3.0]  # kappa_y per element, member 0 (L = 3)
    eps1 = np.zeros(4 * 2)
    eps1.reshape(2, 4)[:, 3] = [10.0, 20.0]  # kappa_z per element, member 1 (L = 1)
    specs = [
        GaugeSpec("a", 0, 1.0, 0.0, 0.01, "axial"),  # boundary 0|1 -> element 0
        GaugeSpec("b", 0, 1.5, 0.0, 0.01, "axial"),
        GaugeSpec("c", 0, 3.0, 0.0, -0.01, "axial"),
        GaugeSpec("d", 1, 0.75, 0.01, 0.0, "axial"),
    ]
    r = S.true_readings(specs, [eps0, eps1], [3.0, 1.0], [3, 2])
    np.testing.assert_allclose(r, [0.01, 0.02, -0.03, -0.2], rtol=1e-14)


# ---- signal chain ---------------------------------------------------------

def test_filter_step_response_after_one_time_constant():
    fc = 5.0
    tau = 1.0 / (2 * np.pi * fc)
    n = 100
    specs = [_g(filter_cutoff=fc)]
    times = np.linspace(0.0, tau, n + 1)
    R, V = _run(specs, times, lambda t: [1.0])
    assert V.all()
    assert R[0, 0] == 0.0  # filter at rest when the step is applied
    assert abs(R[-1, 0] - (1 - math.exp(-1))) < 1e-12
    # and independent of the step size (exact integration)
    R2, _ = _run(specs, np.array([0.0, tau]), lambda t: [1.0])
    assert abs(R2[-1, 0] - (1 - math.exp(-1))) < 1e-12


def test_sampling_100hz_at_1khz_update_holds_between_samples():
    specs = [_g(sample_rate=100.0)]
    times = np.arange(101) * 1e-3
    R, V = _run(specs, times, lambda t: [t])
    idx = np.flatnonzero(V[:, 0])
    np.testing.assert_array_equal(idx, np.arange(0, 101, 10))
    for i in range(101):
        k = 10 * (i // 10)
        assert R[i, 0] == pytest.approx(times[k], abs=1e-15)  # held since the last sample


def test_delay_5ms_shifts_a_ramp_by_5ms():
    specs = [_g(delay=5e-3)]
    times = np.arange(50) * 1e-3
    R, V = _run(specs, times, lambda t: [2.0 * t])
    assert not V[:5, 0].any() and np.isnan(R[:5, 0]).all()
    assert V[5:, 0].all()
    np.testing.assert_allclose(R[5:, 0], 2.0 * (times[5:] - 5e-3), atol=1e-15)


def test_delay_with_slower_sampling():
    specs = [_g(sample_rate=100.0, delay=5e-3)]
    times = np.arange(41) * 1e-3
    R, V = _run(specs, times, lambda t: [t])
    np.testing.assert_array_equal(np.flatnonzero(V[:, 0]), [5, 15, 25, 35])
    assert R[20, 0] == pytest.approx(0.01, abs=1e-15)


def _noise(seed, sigma=1e-4, bias=0.0, n=2000, name="g"):
    specs = [_g(name=name, noise_sigma=sigma, bias=bias, seed=seed)]
    R, _ = _run(specs, np.arange(n) * 1e-3, lambda t: [0.0])
    return R[:, 0]


def test_noise_same_seed_same_sequence_different_seed_different():
    a, b, c = _noise(7), _noise(7), _noise(8)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.1


def test_gauges_in_one_bank_are_independent_and_position_free():
    specs = [_g("g1", noise_sigma=1.0, seed=3), _g("g2", noise_sigma=1.0, seed=3)]
    R, _ = _run(specs, np.arange(2000) * 1e-3, lambda t: [0.0, 0.0])
    assert abs(np.corrcoef(R[:, 0], R[:, 1])[0, 1]) < 0.1
    alone = _noise(3, sigma=1.0, name="g2")
    np.testing.assert_array_equal(R[:, 1], alone)


def test_noise_statistics():
    sigma, bias, n = 2e-5, 1e-4, 20000
    r = _noise(11, sigma=sigma, bias=bias, n=n)
    assert abs(r.std() / sigma - 1) < 0.05
    assert abs(r.mean() - bias) < 3 * sigma / math.sqrt(n)


def test_noise_held_between_samples():
    specs = [_g(noise_sigma=1e-3, sample_rate=100.0, seed=1)]
    R, V = _run(specs, np.arange(30) * 1e-3, lambda t: [0.0])
    np.testing.assert_array_equal(R[1:10, 0], R[0, 0])
    assert R[10, 0] != R[0, 0]


def test_quantization_gives_integer_counts():
    q = 1e-6
    specs = [_g(quantization=q, noise_sigma=3e-6, seed=5)]
    R, _ = _run(specs, np.arange(500) * 1e-3, lambda t: [1e-4 * math.sin(40 * t)])
    counts = R[:, 0] / q
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert len(np.unique(np.round(counts))) > 10


def test_update_is_pure():
    specs = [_g(noise_sigma=1e-4, filter_cutoff=20.0, seed=2)]
    s0 = GaugeBank.init_state(specs, 0.0)
    s1, r1, v1 = GaugeBank.update(specs, s0, 1e-3, [1.0])
    s1b, r1b, _ = GaugeBank.update(specs, s0, 1e-3, [1.0])
    np.testing.assert_array_equal(r1, r1b)
    assert s0.filt[0] == 0.0 and s0.draws[0] == 0
    with pytest.raises(ValueError):
        s0.filt[0] = 1.0  # read-only
    with pytest.raises(ValueError):
        GaugeBank.update(specs, s1, 0.0, [1.0])  # time going backwards


def test_reading_matrix_reads_the_element_that_holds_each_gauge():
    """W eps equals surface_strain of the strains of the element containing the gauge (root side at a
    boundary), for gauges on two members of a strain vector laid out member after member."""
    rng = np.random.default_rng(3)
    lengths, elements = [2.0, 1.5], [4, 3]
    offsets = [0, 16]
    specs = [GaugeSpec("a", 0, 0.5, 0.01, 0.02, "axial"),  # boundary 0|1: element 0
             GaugeSpec("b", 0, 1.9, -0.03, 0.0, "+45", poisson=0.25),
             GaugeSpec("c", 1, 0.0, 0.0, -0.04, "-45"),
             GaugeSpec("d", 1, 1.2, 0.02, 0.05, "axial")]
    W = S.reading_matrix(specs, lengths, elements, offsets)
    eps = rng.standard_normal(28)
    for i, g in enumerate(specs):
        n = elements[g.member]
        e = S.element_at(g.s, lengths[g.member], n)
        row = eps[offsets[g.member]:offsets[g.member] + 4 * n].reshape(n, 4)[e]
        assert (W @ eps)[i] == pytest.approx(S.surface_strain(row, g.y, g.z, g.direction, g.poisson), rel=1e-14)
    assert np.count_nonzero(W[0, 4:]) == 0  # gauge a reads element 0 of member 0 only
    members = [eps[:16], eps[16:]]
    assert np.allclose(S.true_readings(specs, members, lengths, elements), W @ eps, rtol=0, atol=1e-15)
