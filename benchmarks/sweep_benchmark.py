"""Figures of `strainbeam sweep` on this machine (issue "Sweeps beyond one machine"), everything on 127.0.0.1:

    speed-up     the shipped flutter-vs-pitch sweep (config/sweeps/hale_flutter_vs_pitch.yaml, 6 points)
                 on a LocalCluster of 2 workers vs 1, --repeat times alternating; medians, the overhead per
                 task ((workers x wall - sum of the points' own wall times) / points), the share of a core
                 each worker got (the points' CPU time over workers x wall) and the load average
    external     the same sweep through a separately started `dask scheduler` + 2 `dask worker` processes:
                 identical figures to the local run?
    killed       a worker SIGKILLed while it holds a point (external cluster): points ok / failed / missing
    re-run       a sweep interrupted after 2 points, then re-run: how many points ran the second time
    2 deg        the sweep's 2 deg point against `strainbeam flutter hale_wing_aero --about deformed` with
                 the spec's speeds (its JSON)

    .venv/bin/python benchmarks/sweep_benchmark.py [--repeat 3] [--out benchmarks/results/sweep.txt]

The kernels are loaded in every worker before the clock starts (as `strainbeam sweep` does); the
times are of `run_sweep` alone (no cluster start-up).  The machine is shared: the load average is
recorded before and after every timed run.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from strainbeam_ros.sweep import runner  # noqa: E402
from strainbeam_ros.sweep.spec import load_spec  # noqa: E402

SPEC = ROOT / "config" / "sweeps" / "hale_flutter_vs_pitch.yaml"
BIN = Path(sys.executable).parent


def _figures(rows):
    return [{k: v for k, v in r.items() if k not in ("wall_time_s", "cpu_time_s", "worker")} for r in rows]


def _load():
    return [round(x, 2) for x in os.getloadavg()]


def timed(spec, client, workers, tmp):
    before = _load()
    rep = runner.run_sweep(spec, Path(tempfile.mkdtemp(dir=tmp)), client)
    assert rep.ok == len(spec.points), [r.get("error") for r in rep.rows]
    return {"workers": workers, "wall_s": rep.wall_time_s, "overhead_per_task_s": runner.overhead_per_task(rep, workers),
            "point_s": sum(r["wall_time_s"] for r in rep.rows) / len(rep.rows),
            # the share of a core each worker got: below 1 when other work on the machine competes
            "cpu_share": sum(r["cpu_time_s"] for r in rep.rows) / (workers * rep.wall_time_s), "load_before": before,
            "load_after": _load(), "rows": rep.rows}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class External:
    """`dask scheduler --host 127.0.0.1` + 2 `dask worker --host 127.0.0.1 --nthreads 1`."""

    def __enter__(self):
        port = free_port()
        self.addr = f"tcp://127.0.0.1:{port}"
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
        q = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True)
        self.procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                        "--dashboard-address", "127.0.0.1:0"], **q)]
        self.procs += [subprocess.Popen([str(BIN / "dask"), "worker", self.addr, "--host", "127.0.0.1", "--nthreads",
                                         "1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"], **q) for _ in range(2)]
        return self

    def __exit__(self, *exc):
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sweep.txt"))
    args = ap.parse_args(argv)
    spec = load_spec(SPEC)
    tmp = tempfile.mkdtemp(prefix="sweep_bench_")
    runs = {1: [], 2: []}
    res: dict = {"spec": str(SPEC.relative_to(ROOT)), "points": len(spec.points), "cpu_count": os.cpu_count()}
    with runner.connect(workers=1) as (c1, _), runner.connect(workers=2) as (c2, _):
        runner.load_kernels(c1)
        runner.load_kernels(c2)
        for i in range(args.repeat):
            for n, c in ((1, c1), (2, c2)):
                r = timed(spec, c, n, tmp)
                runs[n].append(r)
                print(f"run {i + 1}: {n} worker(s) {r['wall_s']:.1f} s, overhead/task {r['overhead_per_task_s']:.2f} s, "
                      f"load {r['load_before']} -> {r['load_after']}", flush=True)
        local_rows = runs[2][-1]["rows"]

        # the cost of a task itself: many tiny points (modes of a 4-element cantilever, ~10 ms each)
        tiny = Path(tempfile.mkdtemp(dir=tmp)) / "tiny.yaml"
        tiny.write_text("case: cantilever_1m\nrun: {kind: modes, count: 2}\nparameters:\n"
                        "  - {key: structure.sections.isotropic.stiffness.flat_bending, range: {start: 40.0, stop: 60.0, "
                        "num: 40}}\n  - {key: structure.members.0.elements, values: [4]}\n")
        tspec = load_spec(tiny)
        res["dispatch"] = {}
        for n, c in ((1, c1), (2, c2)):
            rep = runner.run_sweep(tspec, Path(tempfile.mkdtemp(dir=tmp)), c)
            res["dispatch"][n] = {"points": len(tspec.points), "wall_s": rep.wall_time_s,
                                  "overhead_per_task_s": runner.overhead_per_task(rep, n)}

        # re-run after an interruption (2 of the 6 points done)
        out = Path(tempfile.mkdtemp(dir=tmp))
        n_seen = []

        def stop(row):
            n_seen.append(row)
            if len(n_seen) == 2:
                raise KeyboardInterrupt

        try:
            runner.run_sweep(spec, out, c2, on_row=stop)
        except KeyboardInterrupt:
            pass
        again = runner.run_sweep(spec, out, c2)
        res["rerun"] = {"done_before": again.done_before, "ran": len(again.ran), "points": len(spec.points),
                        "identical_to_uninterrupted": _figures(again.rows) == _figures(local_rows)}

    with External() as ext:
        from distributed import Client

        with Client(ext.addr, timeout=120) as c:
            c.wait_for_workers(2, timeout=180)
            runner.load_kernels(c)
            ext_rep = runner.run_sweep(spec, Path(tempfile.mkdtemp(dir=tmp)), c)
            res["external"] = {"identical": _figures(ext_rep.rows) == _figures(local_rows),
                               "wall_s": ext_rep.wall_time_s}
            # a worker killed while it holds a point
            box = {}
            out = Path(tempfile.mkdtemp(dir=tmp))
            th = threading.Thread(target=lambda: box.update(rep=runner.run_sweep(spec, out, c)))
            th.start()
            deadline = time.monotonic() + 300
            held = None
            while held is None and time.monotonic() < deadline:
                for w, keys in c.processing().items():
                    if any(str(k).startswith("sweep-point-") for k in keys):
                        held = w
                        break
                else:
                    time.sleep(0.02)
            pid = c.run(os.getpid, workers=[held])[held]
            os.kill(pid, signal.SIGKILL)
            th.join(timeout=900)
            rows, _ = runner.read_results(out)
            res["killed"] = {"pid": pid, "ok": sum(r["status"] == "ok" for r in rows),
                             "failed": sum(r["status"] != "ok" for r in rows),
                             "missing": len(spec.points) - len(rows),
                             "identical": _figures(rows) == _figures(local_rows)}

    two = next(r for r in local_rows if abs(r["structure.members.0.root.pitch"] - 0.03490658503988659) < 1e-15)
    s = spec.options["speeds"]
    cli = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "flutter", "hale_wing_aero", "--about",
                          "deformed", "--speeds", f"{s[0]:g}:{s[-1]:g}:{len(s)}", "--json"], capture_output=True,
                         text=True, check=True)
    cj = json.loads(cli.stdout)
    res["two_deg"] = {"sweep": [two["flutter_speed"], two["flutter_frequency_hz"]],
                      "cli": [cj["flutter_speed_m_s"], cj["flutter_frequency_hz"]],
                      "equal": [two["flutter_speed"], two["flutter_frequency_hz"]]
                      == [cj["flutter_speed_m_s"], cj["flutter_frequency_hz"]]}
    res["flutter_vs_pitch"] = [(round(r["structure.members.0.root.pitch"] * 180 / 3.141592653589793, 6),
                                r["flutter_speed"], r["flutter_frequency_hz"]) for r in local_rows]
    med = {n: statistics.median(r["wall_s"] for r in runs[n]) for n in runs}
    res["speedup"] = {"median_wall_1_s": med[1], "median_wall_2_s": med[2], "speedup": med[1] / med[2],
                      "each": [a["wall_s"] / b["wall_s"] for a, b in zip(runs[1], runs[2])],
                      "median_overhead_per_task_s": {n: statistics.median(r["overhead_per_task_s"] for r in runs[n])
                                                     for n in runs},
                      "median_point_s": {n: statistics.median(r["point_s"] for r in runs[n]) for n in runs},
                      "cpu_share": {n: [r["cpu_share"] for r in runs[n]] for n in runs},
                      "loads": {n: [(r["load_before"], r["load_after"]) for r in runs[n]] for n in runs},
                      "walls": {n: [r["wall_s"] for r in runs[n]] for n in runs}}
    sp = res["speedup"]
    lines = [
        f"strainbeam sweep benchmark, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores "
        f"(shared machine), all on 127.0.0.1",
        f"spec: {res['spec']} ({res['points']} points, flutter about the deformed state, 23 speeds each)",
        "",
        f"speed-up 2 workers vs 1: {sp['speedup']:.2f}x (median wall {sp['median_wall_1_s']:.1f} s vs "
        f"{sp['median_wall_2_s']:.1f} s over {args.repeat} runs; each run: "
        + ", ".join(f"{x:.2f}x" for x in sp["each"]) + ")",
        f"  walls 1 worker: {', '.join(f'{x:.1f}' for x in sp['walls'][1])} s;"
        f" 2 workers: {', '.join(f'{x:.1f}' for x in sp['walls'][2])} s",
        f"  overhead per task (median): 1 worker {sp['median_overhead_per_task_s'][1]:.3f} s, "
        f"2 workers {sp['median_overhead_per_task_s'][2]:.3f} s; a point's own time (median of run means): "
        f"{sp['median_point_s'][1]:.1f} s (1 worker), {sp['median_point_s'][2]:.1f} s (2 workers)",
        "  share of a core each worker got (sum of the points' CPU time / (workers x wall)): "
        + "; ".join(f"{n}w " + ", ".join(f"{x:.2f}" for x in sp["cpu_share"][n]) for n in (1, 2)),
        "  load average (1, 5, 15 min) before -> after each run: "
        + "; ".join(f"{n}w {b}->{a}" for n in (1, 2) for b, a in sp["loads"][n]),
        "dispatch overhead per task (40 points of ~10 ms, results.parquet rewritten after each): "
        + ", ".join(f"{n} worker{'s' if n > 1 else ''} {d['overhead_per_task_s'] * 1e3:.0f} ms "
                    f"({d['wall_s']:.2f} s wall)" for n, d in res["dispatch"].items()),
        f"external scheduler (dask scheduler + 2 dask worker): identical figures to the local run: "
        f"{res['external']['identical']} (wall {res['external']['wall_s']:.1f} s)",
        f"worker SIGKILLed while holding a point: {res['killed']['ok']} ok, {res['killed']['failed']} failed, "
        f"{res['killed']['missing']} missing of {res['points']}; identical figures: {res['killed']['identical']}",
        f"re-run after an interruption at 2 points: {res['rerun']['done_before']} skipped, {res['rerun']['ran']} ran; "
        f"identical to an uninterrupted run: {res['rerun']['identical_to_uninterrupted']}",
        f"2 deg point: sweep {res['two_deg']['sweep'][0]!r} m/s, {res['two_deg']['sweep'][1]!r} Hz; strainbeam flutter "
        f"--about deformed: {res['two_deg']['cli'][0]!r} m/s, {res['two_deg']['cli'][1]!r} Hz; equal: "
        f"{res['two_deg']['equal']}",
        "",
        "flutter vs root pitch (deg, m/s, Hz):",
    ] + [f"  {p:4g}  {u:8.4f}  {f:7.4f}" for p, u, f in res["flutter_vs_pitch"]]
    text = "\n".join(lines) + "\n"
    Path(args.out).write_text(text)
    for n in runs:
        for r in runs[n]:
            r.pop("rows")
    Path(args.out).with_suffix(".json").write_text(json.dumps(res, indent=1, default=str) + "\n")
    print(text)


if __name__ == "__main__":
    main()
