"""`strainbeam plot`: every figure kind is written, non-empty, from the right numbers (a synthetic run with
a known tip sine: the FFT peak is its frequency, the phase plane an ellipse of its amplitude)."""
import numpy as np
import pytest

from strainbeam_ros.cli import main
from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers
from strainbeam_ros.io import beam_run as br
from strainbeam_ros.io import plots
from view_bags import synthetic_bag

FREQ, AMP, DT, N = 1.7, 0.05, 0.01, 2000  # Hz, m, s, samples: 20 s at 100 Hz
CASE = ["cantilever_1m", "structure.elements=2"]  # 1 m, 5 nodes: the synthetic beam's geometry


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("plots") / "bag"
    synthetic_bag(path, FREQ, AMP, DT, N)
    return path


def png_ok(path):
    import matplotlib.image as mpimg

    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] >= 250 and img.shape[1] >= 400
    assert img[..., :3].std() > 0.05  # drawn, not a blank page
    return img


def test_every_kind_is_written_from_the_known_tip_motion(bag, tmp_path):
    run = br.load_run(bag, case=CASE[0], overrides=CASE[1:])
    res = plots.plot_all(run, tmp_path / "out")
    assert set(res.files) == set(plots.KINDS) and not res.skipped
    for kind, path in res.files.items():
        assert path == tmp_path / "out" / f"{kind}.png" and path.stat().st_size > 10_000, kind
        png_ok(path)
    # the figures' numbers: tip z is the imposed sine (from the undeformed, straight beam)
    t = np.arange(N) * DT
    d, what = br.tip_displacement(run)
    assert what == "undeformed"
    np.testing.assert_allclose(d[:, 2], AMP * np.sin(2 * np.pi * FREQ * t), atol=1e-12)
    np.testing.assert_allclose(br.tip_velocity(run)[:, 2], AMP * 2 * np.pi * FREQ * np.cos(2 * np.pi * FREQ * t),
                               atol=1e-12)
    # FFT of the second half: the peak is the input frequency, its height the amplitude
    assert res.fft_window == pytest.approx((10.0, 19.99))
    assert res.peak_hz == pytest.approx(FREQ, abs=0.01)
    f, X, peak, _ = plots.tip_spectrum(run.t, d[:, 2])
    assert X.max() == pytest.approx(AMP, rel=0.02)
    # profiles: evenly spread samples, first and last included
    idx = plots.profile_times(run.t, 8)
    assert idx[0] == 0 and idx[-1] == N - 1 and len(idx) == 8
    late = plots.profile_times(run.t, 5, start=15.0)
    assert run.t[late[0]] == pytest.approx(15.0) and late[-1] == N - 1 and len(late) == 5
    np.testing.assert_allclose(plots.span_axis(run), [0, -1, 0], atol=1e-12)


def test_the_fft_window_and_peak_follow_the_data(tmp_path):
    # another frequency and an explicit start: a plot that always said 1.7 Hz would fail here
    synthetic_bag(tmp_path / "b", freq=0.6, amp=0.2, n=3000)
    run = br.load_run(tmp_path / "b")
    res = plots.plot_all(run, tmp_path / "out", kinds=["tip_fft"], fft_start=5.0)
    assert res.peak_hz == pytest.approx(0.6, abs=0.01) and res.fft_window[0] == pytest.approx(5.0)
    with pytest.raises(br.RunError):
        plots.tip_spectrum(run.t, run.positions[:, -1, 2], start=100.0)


def test_mode_shapes_are_the_cores_modes(tmp_path):
    case = load_case(resolve_case_path("cantilever_1m"), ["structure.elements=10"])
    shapes = plots.mode_shapes(case, count=4, about="undeformed")
    m = solvers.modes_of(case, about="undeformed", count=4)
    assert [s[0] for s in shapes] == pytest.approx(list(m.frequencies_hz))
    assert [s[1] for s in shapes] == list(m.labels)
    f, label, p0, p1, c0, c1 = shapes[0]  # first flat bending: the tip moves most, vertically
    move = p1 - p0
    assert np.abs(move[:, 2]).argmax() == len(p0) - 1
    assert np.abs(move).max() == pytest.approx(0.12 * 1.0, rel=1e-6)  # scaled to 12 % of the span
    assert np.abs(move[:, 2]).max() > 10 * np.abs(move[:, :2]).max()
    # independently: Euler-Bernoulli's first cantilever mode (EI = 50 N m^2, 0.1 kg/m, 1 m), its
    # frequency (beta L)^2 / (2 pi) sqrt(EI / m L^4) and shape, at the plotted nodes
    bl = 1.8751040687
    assert f == pytest.approx(bl**2 / (2 * np.pi) * np.sqrt(50.0 / 0.1), rel=0.005)
    x = np.linalg.norm(p0 - p0[0], axis=1) / 1.0 * bl  # arc length along the straight beam, in span units
    sigma = (np.cosh(bl) + np.cos(bl)) / (np.sinh(bl) + np.sin(bl))
    phi = np.cosh(x) - np.cos(x) - sigma * (np.sinh(x) - np.sin(x))
    np.testing.assert_allclose(move[:, 2] / move[-1, 2], phi / phi[-1], atol=0.01)
    png_ok(plots.plot_modes(case, tmp_path / "modes.png", count=4, about="undeformed"))


def test_plot_cli_writes_the_files_and_reports_what_it_skipped(bag, tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["plot", str(bag), "--out", str(out)]) == 0  # no case in the bag: no modes
    text = capsys.readouterr().out
    assert "modes" in text and "skipped" in text and f"peak {FREQ:.4g} Hz" in text
    assert sorted(p.name for p in out.glob("*.png")) == sorted(f"{k}.png" for k in plots.KINDS if k != "modes")
    assert main(["plot", str(bag), "--out", str(out), "--kinds", "modes"]) == 2
    assert "modes need the case" in capsys.readouterr().err
    assert main(["plot", str(bag), "--out", str(out), "--kinds", "modes", "--case", CASE[0], "--set", CASE[1],
                 "--modes", "3"]) == 0
    assert (out / "modes.png").is_file()
    assert main(["plot", str(tmp_path / "nothing"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no bag at" in err
