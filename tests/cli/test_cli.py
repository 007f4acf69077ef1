"""The `strainbeam` command line, run as a subprocess from the repository root."""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from strainbeam_ros import cli
from strainbeam_ros.config import load_case
from strainbeam_ros.core.solvers import TransientResult
from strainbeam_ros.io.results import load_results, write_results


def run_cli(repo_root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", *args], cwd=repo_root,
                          capture_output=True, text=True, timeout=300)


def ok_json(r: subprocess.CompletedProcess) -> dict:
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr
    return json.loads(r.stdout)


def one_error_line(r: subprocess.CompletedProcess, code: int) -> str:
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("strainbeam: error: ")
    return lines[0]


# ---------------------------------------------------------------- modes

def test_modes_json_ascending_and_table_2(repo_root):
    data = ok_json(run_cli(repo_root, "modes", "cantilever_1m", "--json"))
    modes = data["modes"]
    assert len(modes) == 10
    f = [m["frequency_hz"] for m in modes]
    assert all(a < b for a, b in zip(f, f[1:]))
    assert set(modes[0]) >= {"frequency_hz", "label", "symmetry"}
    flat = [m["frequency_hz"] for m in modes if m["label"] == "flat_bending"]
    # paper Table 2: 12.5, 78.7, 221 Hz
    assert np.allclose(flat[:3], [12.5, 78.7, 221.0], rtol=0.01)


def test_modes_count_and_free_beam_symmetry(repo_root):
    modes = ok_json(run_cli(repo_root, "modes", "free_beam_6m", "--count", "4", "--json"))["modes"]
    assert len(modes) == 4
    assert modes[0]["label"] == "flat_bending" and modes[0]["symmetry"] == "symmetric"
    assert {m["symmetry"] for m in modes} <= {"symmetric", "antisymmetric", "none"}


def test_modes_human_output(repo_root):
    r = run_cli(repo_root, "modes", "hale_wing", "--count", "3")
    assert r.returncode == 0 and r.stderr == ""
    assert "flat_bending" in r.stdout and "torsion" in r.stdout


# ---------------------------------------------------------------- static

def test_static_set_elements_changes_node_count(repo_root):
    base = ok_json(run_cli(repo_root, "static", "cantilever_1m", "--json"))
    ten = ok_json(run_cli(repo_root, "static", "cantilever_1m", "--json", "--set", "structure.elements=10"))
    assert len(base["nodes"]) == 2 * 20 + 1
    assert len(ten["nodes"]) == 2 * 10 + 1
    assert np.allclose(ten["nodes"][-1], [1.0, 0.0, 0.0])


def test_static_tip_under_constant_load(repo_root):
    d = ok_json(run_cli(repo_root, "static", "cantilever_1m", "--json",
                        "--set", "loads.points.0.time.kind=constant", "--set", "loads.points.0.force=[0,0,1]"))
    dz = d["tip"]["displacement"][2]
    # linear cantilever: F L^3 / (3 EI) = 1 / 150 m; 1 N is well inside the linear range
    assert dz == pytest.approx(1.0 / 150.0, rel=0.01)
    assert np.allclose(d["tip"]["position"], np.array([1.0, 0.0, 0.0]) + d["tip"]["displacement"])
    assert d["iterations"] >= 1 and d["residual"] < 1e-6


def test_static_modal(repo_root):
    d = ok_json(run_cli(repo_root, "static", "cantilever_1m", "--json", "--modes", "2",
                        "--set", "loads.points.0.time.kind=constant", "--set", "loads.points.0.force=[0,0,1]"))
    assert d["solver"] == "modal" and d["dof"] == 2
    assert d["tip"]["displacement"][2] == pytest.approx(1.0 / 150.0, rel=0.02)


def test_static_free_beam_is_a_solver_error(repo_root):
    line = one_error_line(run_cli(repo_root, "static", "free_beam_6m", "--json"), 3)
    assert "clamped" in line


# ---------------------------------------------------------------- simulate

def test_simulate_json_steps(repo_root):
    d = ok_json(run_cli(repo_root, "simulate", "cantilever_1m", "--duration", "0.01", "--json"))
    assert d["steps"] == 10
    assert len(d["t"]) == 11 and d["t"][-1] == pytest.approx(0.01)
    assert np.asarray(d["tip_displacement"]).shape == (11, 3)
    assert np.asarray(d["tip_velocity"]).shape == (11, 3)
    assert d["dof"] == 80 and d["wall_time_s"] > 0
    assert "body_velocity" not in d
    assert d["tip_displacement"][-1][2] > 0  # the sine force pushes up first


def test_simulate_out_writes_three_files_and_a_bag(repo_root, tmp_path):
    out = tmp_path / "run"
    r = run_cli(repo_root, "simulate", "cantilever_1m", "--duration", "0.01", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""  # no progress bar when stderr is not a terminal
    assert "cantilever_1m" in r.stdout and "FEM" in r.stdout
    assert sorted(p.name for p in out.iterdir()) == ["bag", "result.npz", "summary.json", "timeseries.csv"]
    from strainbeam_ros.io.bag import bag_info

    info = bag_info(out / "bag")
    assert info.finalized
    counts = {t.topic: t.message_count for t in info.topics}
    assert counts["/beam/poses"] == counts["/beam/state"] == counts["/clock"] == 11  # initial state + 10 steps
    s = json.loads((out / "summary.json").read_text())
    assert s["case"] == "cantilever_1m" and s["steps"] == 10 and s["error"] is None
    assert s["dt"] == 1e-3 and s["duration"] == 0.01
    rows = list(csv.reader((out / "timeseries.csv").open()))
    assert rows[0][:7] == ["t", "tip_dx", "tip_dy", "tip_dz", "tip_vx", "tip_vy", "tip_vz"]  # then the invariants
    assert len(rows) == 12
    with np.load(out / "result.npz") as z:
        for k in ("t", "tip_displacement", "tip_velocity", "nodes", "eps", "body_velocity", "momentum",
                  "energy", "iterations"):
            assert k in z.files
        assert z["nodes"].shape == (11, 41, 3) and z["eps"].shape == (11, 80)
        assert np.allclose(z["tip_displacement"][:, 2], [float(r[3]) for r in rows[1:]], rtol=1e-8, atol=1e-14)


def test_simulate_free_beam_modal_json(repo_root, tmp_path):
    out = tmp_path / "free"
    d = ok_json(run_cli(repo_root, "simulate", "free_beam_6m", "--duration", "0.005", "--modes", "2",
                        "--json", "--out", str(out)))
    assert d["steps"] == 2 and d["solver"] == "modal" and d["dof"] == 2 + 6
    assert np.asarray(d["body_velocity"]).shape == (3, 3)
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[7:10] == ["body_vx", "body_vy", "body_vz"]


def test_simulate_nonconvergence_writes_partial_and_exits_3(repo_root, tmp_path):
    out = tmp_path / "fail"
    r = run_cli(repo_root, "simulate", "cantilever_1m", "--duration", "0.01", "--out", str(out),
                "--set", "transient.max_iterations=1")
    line = one_error_line(r, 3)
    assert "step 1" in line and "residual" in line and str(out) in line
    s = json.loads((out / "summary.json").read_text())
    assert s["error"] and s["steps"] == 0 and s["status"] == "error"
    assert (out / "result.npz").exists() and (out / "timeseries.csv").exists()


def test_simulate_unwritable_out(repo_root, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = run_cli(repo_root, "simulate", "cantilever_1m", "--duration", "0.002", "--out", str(blocker / "sub"))
    line = one_error_line(r, 2)
    # the folder is prepared before the first step, so nothing is simulated into an output that cannot be written
    assert "cannot write to --out" in line and str(blocker / "sub") in line and "Not a directory" in line


@pytest.mark.parametrize("args", [
    ["simulate", "cantilever_1m", "--dt", "-1"],
    ["simulate", "cantilever_1m", "--duration", "0.001", "--dt", "0.01"],
    ["static", "cantilever_1m", "--modes", "x"],
    ["modes", "cantilever_1m", "--count", "0"],
    ["frobnicate", "cantilever_1m"],
    [],
])
def test_usage_errors_are_one_line(repo_root, args):
    one_error_line(run_cli(repo_root, *args), 2)


def test_too_many_modes_is_a_usage_error(repo_root):
    # the cantilever's 20 elements have 20 flat-bending modes (the kind its modal block names): asking for
    # more is the user's to fix (exit 2), not a solver failure (3)
    line = one_error_line(run_cli(repo_root, "static", "cantilever_1m", "--modes", "50", "--json"), 2)
    assert "--modes 50" in line and "only" in line


# ---------------------------------------------------------------- in-process

def test_main_help_returns_zero(capsys):
    assert cli.main(["--help"]) == 0
    assert "simulate" in capsys.readouterr().out


def test_write_results_roundtrip_and_no_temp_files(repo_root, tmp_path):
    case = load_case(repo_root / "config/cases/cantilever_1m.yaml")
    res = TransientResult(t=[0.0, 0.1], tip_position=[np.r_[1.0, 0, 0]] * 2,
                          tip_displacement=[np.zeros(3), np.r_[0.0, 0, np.nan]],
                          tip_velocity=[np.zeros(3)] * 2, energy=[0.0, 1.0], iterations=[0, 3], steps=1,
                          wall_time_s=0.5, error="stopped")
    write_results(tmp_path, res, case, {"solver": "FEM", "dt": 0.1, "duration": 0.2})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.npz", "summary.json", "timeseries.csv"]
    back = load_results(tmp_path)
    assert back["summary"]["error"] == "stopped" and back["summary"]["solver"] == "FEM"
    assert back["summary"]["max_tip_displacement"]["abs_per_axis"] == [0.0, 0.0, 0.0]
    assert back["arrays"]["iterations"].tolist() == [0, 3]
    assert back["arrays"]["nodes"].shape[0] == 0
