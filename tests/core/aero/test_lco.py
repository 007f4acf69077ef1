"""Limit-cycle oscillation of the highly flexible wing at 25 m/s (paper Figs. 18-23, Tables 8-10).

Each run simulates the paper's 100 s from the static aeroelastic state (seeded by a 1 cm/s
tip velocity along the first mode, transient.perturbation), 20 elements, 120 inflow states.
"""
import numpy as np
import pytest
from lco_reference import run

PAPER_MAX_TIP_VELOCITY = 6.27  # m/s, paper Figs. 19 and 22


def lco(t, d, start=85.0, periods=20):
    """(amplitude, frequency) of the vertical tip motion: FFT of 20 periods after 85 s (paper Figs. 20, 23),
    refined by zero padding; amplitude = half the peak-to-peak."""
    sel = t >= start
    z = d[sel, 2]
    dt = t[1] - t[0]
    x = z - z.mean()
    f0 = np.fft.rfftfreq(x.size, dt)[np.argmax(np.abs(np.fft.rfft(x))[1:]) + 1]
    n = min(x.size, int(round(periods / f0 / dt)))
    x = x[:n] - x[:n].mean()
    pad = 32 * n
    X = np.abs(np.fft.rfft(x * np.hanning(n), pad))
    f = np.fft.rfftfreq(pad, dt)
    k = np.argmax(X[1:]) + 1
    return 0.5 * (z.max() - z.min()), f[k], X


@pytest.mark.slow
def test_fem_settles_into_a_one_frequency_lco_with_the_paper_tip_velocity():
    t, d, v = run()
    amp, f, X = lco(t, d)
    assert amp > 0.2  # a developed LCO (m)
    # one frequency: every other spectral peak is well below the fundamental
    k = np.argmax(X[1:]) + 1
    assert X[int(1.5 * k):].max() < 0.25 * X[k]
    # paper: maximum tip velocity 6.27 m/s (of the tip's velocity vector over the run)
    vmax = np.linalg.norm(v, axis=1).max()
    assert vmax == pytest.approx(PAPER_MAX_TIP_VELOCITY, rel=0.10)


def _agree(a, b, rel=0.05):
    return abs(a[0] / b[0] - 1) <= rel and abs(a[1] / b[1] - 1) <= rel


@pytest.mark.slow
def test_modes_about_the_undeformed_shape_need_15_not_4():
    fem = lco(*run()[:2])[:2]
    assert _agree(lco(*run(15)[:2])[:2], fem)
    assert not _agree(lco(*run(4)[:2])[:2], fem)


@pytest.mark.slow
def test_modes_about_the_deformed_shape_need_5_and_4_stay_stable():
    fem = lco(*run()[:2])[:2]
    t, d, v = run(4, "deformed")
    assert np.abs(v[t > 85]).max() < 0.05  # no instability with 4 modes about the 25 m/s shape
    assert _agree(lco(*run(5, "deformed")[:2])[:2], fem)
