"""The same sweep on an existing cluster (`dask scheduler` + 2 `dask worker` processes started here, all on
127.0.0.1): identical results to the LocalCluster, through `strainbeam sweep --scheduler`; a worker
SIGKILLed while it holds a point (the sweep connected through the scheduler file): every point still
completes, the lost one on another process."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from sweep_helpers import figures, write_spec

from strainbeam_ros.sweep import runner
from strainbeam_ros.sweep.spec import load_spec

FLUTTER = """
name: short_flutter_vs_pitch
case: hale_wing_aero
run: {kind: flutter, about: deformed, speeds: {start: 20.0, stop: 34.0, num: 8}}
parameters: [{key: structure.members.0.root.pitch, units: deg, values: [0.0, 2.0, 4.0]}]
"""


def _cli(*argv, timeout=600):
    return subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "sweep", *argv], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})


def test_an_external_scheduler_gives_the_local_clusters_results(tmp_path, local_client, external_cluster):
    addr, _, _ = external_cluster
    f = write_spec(tmp_path / "fl.yaml", FLUTTER)
    runner.run_sweep(load_spec(f), tmp_path / "local", local_client[0])
    r = _cli(str(f), "--scheduler", addr, "--out", str(tmp_path / "ext"))
    assert r.returncode == 0, r.stderr
    assert f"cluster:    scheduler {addr}, 2 workers" in r.stdout
    local, _ = runner.read_results(tmp_path / "local")
    ext, meta = runner.read_results(tmp_path / "ext")
    assert [row["status"] for row in ext] == ["ok"] * 3
    assert figures(ext) == figures(local)
    assert meta["name"] == "short_flutter_vs_pitch" and meta["points"] == 3
    assert ext[0]["flutter_speed"] > ext[1]["flutter_speed"] > ext[2]["flutter_speed"]  # pitch lowers it


def _wait(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.02)  # polling the scheduler's state, not waiting on time
    raise AssertionError(f"timed out waiting for {what}")


def test_a_worker_killed_mid_sweep_loses_no_point(tmp_path, external_cluster):
    _, sched_file, client = external_cluster
    client.wait_for_workers(2, timeout=180)
    f = write_spec(tmp_path / "sim.yaml", """
case: hale_wing_aero
set: [aero.speed=22.0, aero.turbulence.sigma=0.5, transient.perturbation=0.0]
run: {kind: simulate, duration: 6.0, aero: embedded, outputs: [tip, gauges]}
parameters: [{key: aero.turbulence.seed, values: [1, 2, 3, 4]}]
""")
    spec = load_spec(f)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "strainbeam_ros.cli", "sweep", str(f), "--scheduler-file",
                             str(sched_file), "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    try:
        def holding():
            for w, keys in client.processing().items():
                pts = [k for k in keys if str(k).startswith("sweep-point-")]
                if pts:
                    return w, pts[0]
            return None

        worker, key = _wait(holding, 300, "a worker to hold a sweep point")
        pid = client.run(os.getpid, workers=[worker])[worker]
        os.kill(pid, signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    rows, _ = runner.read_results(out)
    assert [r["point"] for r in rows] == [0, 1, 2, 3] and all(r["status"] == "ok" for r in rows)
    lost = next(r for r in rows if key.startswith(f"sweep-point-{r['hash']}-"))
    assert lost["worker"].split(":")[-1] != str(pid)  # recomputed elsewhere (the nanny's new process, or the other)
    assert not psutil_alive(pid)
    assert {p.hash for p in spec.points} == {r["hash"] for r in rows}


def psutil_alive(pid: int) -> bool:
    import psutil

    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False
