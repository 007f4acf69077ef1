"""Which pictures `strainbeam plot SWEEP_DIR` draws for which sweep (io/sweep_plots.py), on tables of the
shape runner.read_results returns; no cluster."""
from __future__ import annotations

import math

import numpy as np

from strainbeam_ros.io import sweep_plots

PNG = b"\x89PNG\r\n\x1a\n"


def _meta(kind, *params):
    return {"name": "t", "kind": kind, "parameters": [dict(key=k, units=u, random=r, group=None)
                                                     for k, u, r in params]}


def test_a_flutter_grid_over_two_keys_is_a_map_and_one_key_a_curve(tmp_path):
    rows = [{"point": i, "status": "ok", "structure.members.0.root.pitch": math.radians(p), "aero.altitude": h,
             "flutter_speed": 30.0 - p - h / 1e4, "flutter_frequency_hz": 3.0 - 0.4 * p}
            for i, (p, h) in enumerate((p, h) for p in (0, 1, 2) for h in (18000.0, 20000.0))]
    rows[3]["status"], rows[3]["flutter_speed"] = "failed", None
    res = sweep_plots.plot_sweep(rows, _meta("flutter", ("structure.members.0.root.pitch", "deg", False),
                                             ("aero.altitude", "", False)), tmp_path)
    assert list(res.files) == ["flutter_map"] and res.files["flutter_map"].read_bytes()[:8] == PNG
    xs, ys, z, xl, _ = sweep_plots._grid(rows, {"key": "structure.members.0.root.pitch", "units": "deg"},
                                         {"key": "aero.altitude"}, "flutter_speed")
    assert xs.tolist() == [0.0, 1.0, 2.0] and ys.tolist() == [18000.0, 20000.0] and "[deg]" in xl
    assert np.isnan(z[1, 1]) and z[0, 2] == 30.0 - 2 - 1.8  # the failed point is a hole, not a value
    one = sweep_plots.plot_sweep(rows[::2], _meta("flutter", ("structure.members.0.root.pitch", "deg", False)),
                                 tmp_path / "one")
    assert list(one.files) == ["flutter_vs"] and one.files["flutter_vs"].name == "flutter_vs_pitch.png"


def test_simulate_sweeps_draw_lco_over_speed_and_exceedance_over_seeds(tmp_path):
    lco = [{"point": i, "status": "ok", "aero.speed": u, "lco_amplitude": 0.1 * (u - 23), "lco_frequency_hz": 1.7,
            "tip_z_max": 3.0} for i, u in enumerate((24.0, 25.0, 26.0))]
    res = sweep_plots.plot_sweep(lco, _meta("simulate", ("aero.speed", "", False)), tmp_path)
    assert list(res.files) == ["lco_vs"] and res.files["lco_vs"].name == "lco_vs_speed.png"
    gust = [{"point": i, "status": "ok", "aero.turbulence.seed": s, "root_bending_strain_peak": 1e-3 * (1 + i)}
            for i, s in enumerate((3, 9, 4, 1))]
    for meta in (_meta("simulate", ("aero.turbulence.seed", "", True)),  # drawn seeds
                 _meta("simulate", ("aero.turbulence.seed", "", False))):  # or a list of them
        res = sweep_plots.plot_sweep(gust, meta, tmp_path / "g")
        assert list(res.files) == ["exceedance"]
    none = sweep_plots.plot_sweep([{"point": 0, "status": "ok", "x": 1.0}], _meta("modes"), tmp_path / "n")
    assert not none.files and "figures_vs" in none.skipped
