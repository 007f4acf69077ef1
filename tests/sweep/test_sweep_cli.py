"""`strainbeam sweep` and `strainbeam plot SWEEP_DIR` as a user runs them; runs that are not sweeps
import neither dask nor pyarrow."""
from __future__ import annotations

import json
import os
import subprocess
import sys

from sweep_helpers import write_spec

from strainbeam_ros.sweep import runner

PROBE = r"""
import io, json, sys, contextlib
from strainbeam_ros import cli
with contextlib.redirect_stdout(io.StringIO()):
    code = cli.main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def _run(*argv, timeout=600):
    return subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", *argv], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})


def test_runs_that_are_not_sweeps_import_no_dask_nor_pyarrow():
    for argv in (["modes", "cantilever_1m", "--json"], ["static", "hale_wing_aero", "--json"]):
        out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
        res = json.loads(out.stdout.strip().splitlines()[-1])
        assert res["code"] == 0
        heavy = [m for m in res["modules"] if m.split(".")[0] in ("dask", "distributed", "pyarrow")]
        assert heavy == [], argv


def test_failed_points_exit_3_with_one_line_and_plot_draws_the_rest(tmp_path, external_cluster):
    addr, _, _ = external_cluster
    f = write_spec(tmp_path / "s.yaml", """
name: boundary_and_elements
case: cantilever_1m
set: [loads.points.0.time.kind=constant]
run: {kind: static}
parameters:
  - key: structure.boundary
    values: [clamped, free]
  - key: structure.members.0.elements
    values: [4, 8]
""")
    out = tmp_path / "out"
    r = _run("sweep", str(f), "--scheduler", addr, "--out", str(out))
    assert r.returncode == 3
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("strainbeam: error: sweep boundary_and_elements: 2 of 4 points "
                                               "failed (point 2: SolverError: ")
    assert "dashboard:  http://127.0.0.1:" in r.stdout or "dashboard:  none" in r.stdout
    rows, _ = runner.read_results(out)
    assert [r_["status"] for r_ in rows] == ["ok", "ok", "failed", "failed"]
    p = _run("plot", str(out))
    assert p.returncode == 0, p.stderr
    # two grid parameters: the per-parameter figure is skipped with its reason, not drawn wrong
    assert "figures_vs         skipped: needs one grid parameter, the sweep has 2" in p.stdout
    assert _run("plot", str(tmp_path / "nothing")).returncode == 2
    bad = _run("sweep", str(f), "--scheduler", addr, "--workers", "2")
    assert bad.returncode == 2 and "--workers sizes the local cluster" in bad.stderr


def test_local_cluster_from_the_cli_prints_its_loopback_dashboard(tmp_path):
    f = write_spec(tmp_path / "m.yaml", """
case: cantilever_1m
run: {kind: modes, count: 2}
parameters: [{key: structure.members.0.elements, values: [4, 6, 8]}]
""")
    r = _run("sweep", str(f), "--workers", "2", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    lines = dict(line.split(":", 1) for line in r.stdout.splitlines() if ":" in line)
    assert lines["cluster"].strip().startswith("LocalCluster tcp://127.0.0.1:") and "2 workers" in lines["cluster"]
    assert lines["dashboard"].strip().startswith("http://127.0.0.1:")
    assert "0 already done, 3 run: 3 ok, 0 failed" in lines["points"]
    again = _run("sweep", str(f), "--workers", "1", "--out", str(tmp_path / "out"))
    assert again.returncode == 0 and "3 already done, 0 run" in again.stdout
    assert "none needed: every point is done" in again.stdout  # no cluster started for nothing to run
    p = _run("plot", str(tmp_path / "out"), "--out", str(tmp_path / "png"))
    assert p.returncode == 0 and (tmp_path / "png" / "figures_vs_elements.png").is_file()
