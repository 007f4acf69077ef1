"""Sweeps on a 2-worker LocalCluster on 127.0.0.1: the points run the CLI's physics, a failed point
records its error while the others go on, an interrupted sweep keeps its finished points and a re-run
runs only the missing ones, --keep runs, everything on loopback, and the pictures."""
from __future__ import annotations

import contextlib
import io
import json
import math
import os

import numpy as np
import psutil
import pytest
from sweep_helpers import figures, write_spec

from strainbeam_ros import cli
from strainbeam_ros.io import sweep_plots
from strainbeam_ros.sweep import runner
from strainbeam_ros.sweep.spec import load_spec


def _cli_json(*argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert cli.main(list(argv) + ["--json"]) == 0
    return json.loads(buf.getvalue())


STATIC = """
case: cantilever_1m
set: [loads.points.0.time.kind=constant]
run: {kind: static}
parameters:
  - key: structure.members.0.elements
    values: %s
"""


def test_modes_points_are_the_cli_modes_and_converge_to_table_2(tmp_path, local_client):
    client, _ = local_client
    spec = load_spec(write_spec(tmp_path / "m.yaml", """
case: cantilever_1m
run: {kind: modes, count: 3}
parameters: [{key: structure.members.0.elements, values: [5, 10, 20]}]
"""))
    rep = runner.run_sweep(spec, tmp_path / "out", client)
    assert rep.complete and rep.ok == 3 and rep.failed == 0
    rows, meta = runner.read_results(tmp_path / "out")
    assert [r["structure.members.0.elements"] for r in rows] == [5, 10, 20] and meta["kind"] == "modes"
    cli_modes = _cli_json("modes", "cantilever_1m", "--count", "3", "--set", "structure.members.0.elements=10")
    assert [rows[1][f"frequency_hz_{i}"] for i in (1, 2, 3)] == [m["frequency_hz"] for m in cli_modes["modes"]]
    assert [rows[1][f"label_{i}"] for i in (1, 2, 3)] == [m["label"] for m in cli_modes["modes"]]
    # Table 2 (20 elements): 12.5 Hz flat bending; the error falls with refinement
    f1 = np.array([r["frequency_hz_1"] for r in rows])
    assert abs(f1[-1] - 12.5) / 12.5 < 0.01
    assert np.all(np.diff(np.abs(f1 - f1[-1])[:2]) < 0) and f1[0] > f1[1] > f1[2]
    res = sweep_plots.plot_sweep(rows, meta, tmp_path / "plots")
    assert res.files["figures_vs"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failed_point_records_its_error_and_the_others_go_on(tmp_path, local_client):
    client, _ = local_client
    spec = load_spec(write_spec(tmp_path / "f.yaml", """
case: cantilever_1m
set: [loads.points.0.time.kind=constant]
run: {kind: static}
parameters: [{key: structure.boundary, values: [clamped, free, clamped]}]
"""))
    rep = runner.run_sweep(spec, tmp_path / "out", client)
    assert rep.ok == 2 and rep.failed == 1 and rep.complete
    assert len(rep.ran) == 2  # the two clamped points are one case, one hash: one task
    rows, _ = runner.read_results(tmp_path / "out")
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    assert "static solution needs a clamped structure" in rows[1]["error"]
    st = _cli_json("static", "cantilever_1m", "--set", "loads.points.0.time.kind=constant")
    assert [rows[0]["tip_x"], rows[0]["tip_y"], rows[0]["tip_z"]] == st["tip"]["displacement"]
    assert rows[2]["tip_z"] == rows[0]["tip_z"]
    # a re-run retries the failed point only
    again = runner.run_sweep(spec, tmp_path / "out", client)
    assert again.done_before == 2 and again.ran == [spec.points[1].hash] and again.failed == 1


def test_an_interrupted_sweep_keeps_its_points_and_a_rerun_runs_only_the_missing(tmp_path, local_client):
    client, _ = local_client
    spec = load_spec(write_spec(tmp_path / "s.yaml", STATIC % "[4, 6, 8, 10, 12, 14]"))
    out = tmp_path / "out"
    seen = []

    def interrupt_after_two(row):
        seen.append(row)
        if len(seen) == 2:
            raise KeyboardInterrupt  # what Ctrl-C does in the loop

    with pytest.raises(KeyboardInterrupt):
        runner.run_sweep(spec, out, client, on_row=interrupt_after_two)
    first, _ = runner.read_results(out)
    assert len(first) == 2 and all(r["status"] == "ok" for r in first)
    done = {r["hash"] for r in first}
    rep = runner.run_sweep(spec, out, client)
    assert rep.done_before == 2 and sorted(rep.ran) == sorted(p.hash for p in spec.points if p.hash not in done)
    rows, _ = runner.read_results(out)
    assert [r["point"] for r in rows] == list(range(6)) and all(r["status"] == "ok" for r in rows)
    kept = {r["hash"]: r for r in rows}
    for r in first:  # the finished points were not run again: their worker and wall time are the first run's
        assert kept[r["hash"]] == r
    assert runner.run_sweep(spec, out, client).ran == []


def test_keep_runs_writes_each_points_full_output(tmp_path, local_client):
    client, _ = local_client
    spec = load_spec(write_spec(tmp_path / "k.yaml", STATIC % "[4, 8]"))
    runner.run_sweep(spec, tmp_path / "out", client, keep_runs=True)
    rows, _ = runner.read_results(tmp_path / "out")
    for r in rows:
        with np.load(tmp_path / "out" / "runs" / f"{r['hash']}.npz") as z:
            nodes = z["nodes"]
        assert nodes.shape == (2 * r["structure.members.0.elements"] + 1, 3)  # end and middle nodes
        assert nodes[-1, 2] == r["tip_z"]  # the tip node's height (the undeformed tip is at z = 0)


def test_the_2_deg_point_equals_strainbeam_flutter_about_deformed(tmp_path, local_client):
    client, _ = local_client
    spec = load_spec(write_spec(tmp_path / "fl.yaml", """
case: hale_wing_aero
run: {kind: flutter, about: deformed, speeds: {start: 21.0, stop: 26.0, num: 6}}
parameters: [{key: structure.members.0.root.pitch, units: deg, values: [2.0]}]
"""))
    runner.run_sweep(spec, tmp_path / "out", client)
    rows, _ = runner.read_results(tmp_path / "out")
    cli_out = _cli_json("flutter", "hale_wing_aero", "--about", "deformed", "--speeds", "21:26:6")
    assert rows[0]["status"] == "ok"
    assert rows[0]["flutter_speed"] == cli_out["flutter_speed_m_s"]
    assert rows[0]["flutter_frequency_hz"] == cli_out["flutter_frequency_hz"]
    assert rows[0]["divergence_speed"] == cli_out["divergence_speed_m_s"]
    assert abs(rows[0]["flutter_speed"] - 23.3) / 23.3 < 0.05  # paper Table 7, nonlinear flutter at 2 deg


def test_gust_records_peaks_seeded_and_exceedance(tmp_path, local_client):
    client, _ = local_client
    text = """
case: hale_wing_aero
set: [aero.speed=22.0, transient.perturbation=0.0]
run: {kind: simulate, duration: 1.0, aero: embedded, outputs: [tip, gauges]}
parameters:
  - key: aero.turbulence.sigma
    values: [0.0, 0.5]
  - key: aero.turbulence.seed
    random: {seed: 5, count: 2, integers: [0, 1000]}
"""
    spec = load_spec(write_spec(tmp_path / "g.yaml", text))
    rep = runner.run_sweep(spec, tmp_path / "out", client)
    assert rep.ok == 4
    rows, meta = runner.read_results(tmp_path / "out")
    calm = [r for r in rows if r["aero.turbulence.sigma"] == 0.0]
    gusty = [r for r in rows if r["aero.turbulence.sigma"] > 0.0]
    static = _cli_json("static", "hale_wing_aero", "--set", "aero.speed=22.0")
    for r in calm:  # without turbulence the run stays at the static aeroelastic state it starts from
        assert r["root_bending_strain_increment_peak"] < 1e-9 * r["root_bending_strain_peak"]
        assert r["tip_z_max"] == pytest.approx(static["tip"]["displacement"][2], rel=1e-6)
    for r in gusty:
        assert r["root_bending_strain_increment_peak"] > 1e-6
    assert gusty[0]["root_bending_strain_peak"] != gusty[1]["root_bending_strain_peak"]  # different seeds
    again = runner.run_sweep(load_spec(write_spec(tmp_path / "g2.yaml", text)), tmp_path / "out2", client)
    assert figures(again.rows) == figures(rows)  # a record is reproducible from its seed
    res = sweep_plots.plot_sweep(rows, meta, tmp_path / "plots")
    assert res.files["exceedance"].is_file()


def test_exceedance_curve_is_the_weibull_plotting_position():
    x, p = sweep_plots.exceedance_curve([3.0, 1.0, float("nan"), 2.0])
    assert x.tolist() == [3.0, 2.0, 1.0] and p.tolist() == [0.25, 0.5, 0.75]


def test_the_clusters_listen_on_loopback_only_with_single_threaded_blas(local_client, external_cluster):
    # the LocalCluster (scheduler here, nannies and workers children) and the external dask processes
    # (children too): even a worker's HTTP server listens on every interface unless told otherwise
    client, info = local_client
    assert info.scheduler.startswith("tcp://127.0.0.1:") and info.dashboard.startswith("http://127.0.0.1:")
    me = psutil.Process()
    procs = [me] + me.children(recursive=True)
    listening = [c for p in procs for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
    assert len(listening) >= 10  # 2 schedulers, their dashboards, 4 nannies, 4 workers and their HTTP servers
    assert {c.laddr.ip for c in listening} == {"127.0.0.1"}
    for c in (client, external_cluster[2]):
        assert set(c.run(lambda: os.environ.get("OPENBLAS_NUM_THREADS")).values()) == {"1"}
    assert all(w["host"] == "127.0.0.1" for w in client.scheduler_info()["workers"].values())
    assert math.isfinite(runner.load_kernels(client))
