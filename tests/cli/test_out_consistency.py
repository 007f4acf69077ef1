"""`simulate --out` is all-or-consistent: the folder holds the bag and the result files of one run, whether
the run completes, is interrupted by a real SIGINT, or hits a file-size cap (RLIMIT_FSIZE) part way."""
from __future__ import annotations

import csv
import json
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from strainbeam_ros import cli
from strainbeam_ros.io import bag as bagio

TIMEOUT = 300.0  # generous: the machine is shared and loaded


def start(repo_root: Path, out: Path, *extra: str, preexec=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "strainbeam_ros.cli", "simulate", "cantilever_1m", "--out",
                             str(out), *extra], cwd=repo_root, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=preexec)


def wait_for(cond, proc: subprocess.Popen, what: str):
    """Poll a condition on the run's files until it holds (never a fixed sleep)."""
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        assert proc.poll() is None, f"the run ended before {what}: {proc.communicate()}"
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"timed out waiting for {what}")


def summary(out: Path) -> dict | None:
    try:
        return json.loads((out / "summary.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def mcap_size(out: Path) -> int:
    f = out / "bag" / "bag_0.mcap"
    return f.stat().st_size if f.exists() else 0


def finish(proc: subprocess.Popen) -> tuple[int, str]:
    _, err = proc.communicate(timeout=TIMEOUT)
    return proc.returncode, err


def one_line(code: int, err: str, expected: int) -> str:
    assert code == expected, (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("strainbeam: error: "), err
    return lines[0]


def beam_state_times(bag_dir: Path) -> np.ndarray:
    return np.array([m.log_time_ns for m in bagio.read_messages(bag_dir, topics=["/beam/state"])], dtype=np.int64)


def assert_results_of_one_run(out: Path, bag_times_ns: np.ndarray, expect_all_in_bag: bool = True) -> dict:
    """summary, timeseries and arrays agree with each other, and with the bag's /beam/state samples."""
    s = summary(out)
    with np.load(out / "result.npz") as z:
        t = z["t"]
    with open(out / "timeseries.csv") as f:
        rows = list(csv.reader(f))[1:]
    assert s["outputs"] == len(t) == len(rows) == s["steps"] + 1  # output_every = 1 in the cantilever case
    assert np.allclose([float(r[0]) for r in rows], t)
    assert s["t_end"] == pytest.approx(t[-1])
    if expect_all_in_bag:  # every computed state is in the bag, and nothing else
        assert len(bag_times_ns) == len(t)
        assert np.array_equal(bag_times_ns, np.round(t * 1e9).astype(np.int64))
    return s


def test_sigint_into_a_fresh_folder_keeps_every_computed_step(repo_root, tmp_path):
    out = tmp_path / "run"
    proc = start(repo_root, out, "--duration", "60")
    # the run is under way once its first chunks (0.1 s of sim time each at most) are in the bag file
    wait_for(lambda: mcap_size(out) > 100_000, proc, "the first bag chunks")
    proc.send_signal(signal.SIGINT)
    line = one_line(*finish(proc), 130)
    s = summary(out)
    assert s["status"] == "interrupted" and 0 < s["steps"] < 60000
    assert line == (f"strainbeam: error: simulate cantilever_1m: interrupted at t = {s['t_end']:.6g} s; "
                    f"partial results written to {out}")
    assert s["error"] == f"interrupted at t = {s['t_end']:.6g} s"
    info = bagio.bag_info(out / "bag")
    assert info.finalized  # closed properly: metadata.yaml and the MCAP summary
    assert_results_of_one_run(out, beam_state_times(out / "bag"))
    assert sorted(p.name for p in out.iterdir()) == ["bag", "result.npz", "summary.json", "timeseries.csv"]


def test_sigterm_is_kept_like_sigint_with_its_own_exit_code(repo_root, tmp_path):
    out = tmp_path / "run"
    proc = start(repo_root, out, "--duration", "60")
    wait_for(lambda: mcap_size(out) > 100_000, proc, "the first bag chunks")
    proc.send_signal(signal.SIGTERM)  # e.g. `timeout`, a batch system
    line = one_line(*finish(proc), 143)
    s = summary(out)
    assert s["status"] == "interrupted" and s["error"] == f"terminated (SIGTERM) at t = {s['t_end']:.6g} s"
    assert line == f"strainbeam: error: simulate cantilever_1m: {s['error']}; partial results written to {out}"
    assert bagio.bag_info(out / "bag").finalized
    assert_results_of_one_run(out, beam_state_times(out / "bag"))


def test_sigint_into_an_earlier_runs_folder_never_mixes_the_runs(repo_root, tmp_path):
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "simulate", "cantilever_1m", "--out", str(out),
                        "--duration", "0.01"], cwd=repo_root, capture_output=True, text=True, timeout=TIMEOUT)
    assert r.returncode == 0, r.stderr
    earlier = summary(out)
    assert earlier["status"] == "complete" and earlier["steps"] == 10
    old_csv = (out / "timeseries.csv").read_text()

    proc = start(repo_root, out, "--duration", "60")
    seen = []

    def observe():
        # what a reader sees at any moment: either the earlier run whole, or the new run marked running and
        # none of the earlier run's files beside it
        names = {p.name for p in out.iterdir()}
        s = summary(out)
        seen.append((frozenset(names), None if s is None else s["status"]))
        if s is not None and s["status"] == "running":
            assert "timeseries.csv" not in names and "result.npz" not in names, names
            assert s["steps"] == 0 and s["duration"] == 60
        if "timeseries.csv" in names and s is not None and s["status"] == "complete":
            assert (out / "timeseries.csv").read_text() == old_csv  # still the earlier run, whole
        return s is not None and s["status"] == "running" and mcap_size(out) > 100_000

    wait_for(observe, proc, "the new run's bag chunks")
    proc.send_signal(signal.SIGINT)
    one_line(*finish(proc), 130)
    s = summary(out)
    assert s["status"] == "interrupted" and s["steps"] > 10
    assert_results_of_one_run(out, beam_state_times(out / "bag"))
    assert (out / "timeseries.csv").read_text() != old_csv
    assert sorted(p.name for p in out.iterdir()) == ["bag", "result.npz", "summary.json", "timeseries.csv"]
    assert any(st == "running" for _, st in seen)


def _cap_file_size(limit: int):
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return preexec


def test_file_size_cap_keeps_the_data_before_it(repo_root, tmp_path):
    """`ulimit -f 500` (500 blocks of 1 KiB): the bag file stops at 512000 bytes.  Before: the first 1 MiB chunk
    was cut, `bag repair` recovered 0 messages and no result file was written."""
    cap = 500 * 1024
    out = tmp_path / "run"
    proc = start(repo_root, out, "--duration", "5", preexec=_cap_file_size(cap))
    code, err = finish(proc)
    line = one_line(code, err, 2)
    s = summary(out)
    assert s["status"] == "error"
    assert line == f"strainbeam: error: simulate cantilever_1m: {s['error']}; partial results written to {out}"
    assert "cannot write bag file" in s["error"] and "file too large" in s["error"]
    assert (out / "bag" / "bag_0.mcap").stat().st_size == cap
    t_end = s["t_end"]
    assert 0 < s["steps"] < 5000

    repaired = bagio.repair(out / "bag", tmp_path / "repaired")
    times = beam_state_times(tmp_path / "repaired")
    assert repaired.message_count > 0 and len(times) > 0
    # the loss is the chunk being written when the cap hit: less than its 0.1 s of sim time (plus the step
    # whose messages triggered it)
    lost = t_end - times[-1] * 1e-9
    assert 0 <= lost <= cli.OUT_CHUNK_DURATION_NS * 1e-9 + 1e-3 + 1e-9, lost
    # the results hold every step up to the failing one; the bag's recovered samples are the same states
    with np.load(out / "result.npz") as z:
        t = z["t"]
    assert np.array_equal(times, np.round(t[:len(times)] * 1e9).astype(np.int64))
    assert_results_of_one_run(out, times, expect_all_in_bag=False)


def test_out_beside_something_that_is_not_a_bag_is_refused_untouched(repo_root, tmp_path):
    out = tmp_path / "run"
    (out / "bag").mkdir(parents=True)
    (out / "bag" / "notes.txt").write_text("mine")
    (out / "summary.json").write_text("{}")
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "simulate", "cantilever_1m", "--out", str(out),
                        "--duration", "0.002"], cwd=repo_root, capture_output=True, text=True, timeout=TIMEOUT)
    line = one_line(r.returncode, r.stderr, 2)
    assert line == f"strainbeam: error: --out {out}: {out / 'bag'} exists and is not a bag; not replacing it"
    assert (out / "bag" / "notes.txt").read_text() == "mine" and (out / "summary.json").read_text() == "{}"
