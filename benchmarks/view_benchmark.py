#!/usr/bin/env python
"""How long `strainbeam view` takes on a 100 s run (issue 5: under 30 s).

    .venv/bin/python benchmarks/view_benchmark.py [--bag DIR] [--repeats 3] [--steps 10000] [--json OUT]

Times `strainbeam view BAG --save FILE.rrd` as a user runs it (a fresh process: start-up, reading
and decoding the bag, logging to rerun, writing the file), median of --repeats runs, plus the
split between reading the bag (load_run) and the rerun conversion (save_rrd) in this process.

--bag: a recorded run, e.g. `strainbeam simulate hale_wing_aero --out DIR` (then DIR/bag: 10 000
steps of the 16 m wing, 41 nodes, 20 aero strips, 2 gauges).  Without it the script records 1 s
of that case with the project's offline recorder and repeats those 101 states, restamped, up to
--steps samples: every topic, type and message size of a 100 s run, without simulating 100 s.
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import json
import platform
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

CASE = "hale_wing_aero"
LIMIT_S = 30.0


def synthetic_run(folder: Path, steps: int, dt: float = 0.01) -> Path:
    """A bag of `steps` samples: 1 s of the LCO case recorded, its states cycled and restamped."""
    from strainbeam_ros.config import load_case, resolve_case_path
    from strainbeam_ros.io.bag import BagWriter, bag_info, read_messages
    from strainbeam_ros.ros import offline

    seed = folder / "seed"
    offline.record(load_case(resolve_case_path(CASE)), seed, duration=1.0, aero_mode="node")
    per_step: dict[int, list] = {}
    for m in read_messages(seed):
        per_step.setdefault(m.log_time_ns, []).append(m)
    states = [per_step[k] for k in sorted(per_step)][1:]  # the 100 states after the start
    out = folder / "bag"
    step_ns = int(round(dt * 1e9))
    with BagWriter(out, custom_data={"case": CASE}) as bag:
        for t in bag_info(seed).topics:
            bag.add_topic(t.topic, t.type_name, t.offered_qos_profiles)
        for k in range(steps):
            ns = k * step_ns
            stamp = struct.pack("<iI", ns // 1_000_000_000, ns % 1_000_000_000)
            for m in states[k % len(states)]:
                # every one of these types starts with a Header (or Clock's time): the stamp is bytes 4..12
                bag.write(m.topic, ns, m.data[:4] + stamp + m.data[12:])
    return out


def time_view(bag: Path, out: Path) -> float:
    env = dict(os.environ, XDG_CONFIG_HOME=str(out.parent / "xdg"))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "view", str(bag), "--save", str(out)],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="wall time of `strainbeam view` on a 100 s run")
    ap.add_argument("--bag", default=None, help="a recorded run (default: a synthetic 100 s one)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=10_000, help="samples of the synthetic run (default 10000)")
    ap.add_argument("--json", default=None, help="also write the numbers here")
    args = ap.parse_args(argv)

    from strainbeam_ros.io import beam_run as br
    from strainbeam_ros.io import rerun_view as rv

    with tempfile.TemporaryDirectory(prefix="view_bench_") as tmp:
        tmp = Path(tmp)
        if args.bag:
            bag, kind = Path(args.bag), "recorded"
        else:
            t0 = time.perf_counter()
            bag, kind = synthetic_run(tmp, args.steps), "synthetic"
            print(f"synthetic run of {args.steps} samples built in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        runs = []
        for i in range(args.repeats):
            runs.append(time_view(bag, tmp / f"view{i}.rrd"))
            print(f"run {i + 1}: {runs[-1]:.2f} s", file=sys.stderr)
        t0 = time.perf_counter()
        run = br.load_run(bag, case=CASE if kind == "synthetic" else None)
        t1 = time.perf_counter()
        rv.save_rrd(run, tmp / "split.rrd")
        t2 = time.perf_counter()
        size = (tmp / "view0.rrd").stat().st_size
        bag_size = sum(p.stat().st_size for p in Path(bag).glob("*.mcap")) if Path(bag).is_dir() else Path(bag).stat().st_size
        res = {"bag": str(bag), "kind": kind, "samples": len(run.t), "sim_time_s": float(run.t[-1] - run.t[0]),
               "nodes": run.n_nodes, "bag_mb": round(bag_size / 1e6, 1), "rrd_mb": round(size / 1e6, 1),
               "view_wall_s": [round(x, 2) for x in runs], "view_median_s": round(statistics.median(runs), 2),
               "load_run_s": round(t1 - t0, 2), "save_rrd_s": round(t2 - t1, 2), "limit_s": LIMIT_S,
               "machine": f"{platform.platform()}, {os.cpu_count()} cpus, load {os.getloadavg()[0]:.2f}"}
    print(f"strainbeam view, {res['kind']} run: {res['samples']} samples ({res['sim_time_s']:.0f} s), "
          f"{res['nodes']} nodes, bag {res['bag_mb']} MB -> rrd {res['rrd_mb']} MB")
    print(f"  wall {res['view_median_s']:.2f} s median of {len(runs)} ({', '.join(f'{x:.2f}' for x in runs)}); "
          f"in-process: read {res['load_run_s']:.2f} s + rerun {res['save_rrd_s']:.2f} s; limit {LIMIT_S:g} s")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1) + "\n")
    return 0 if res["view_median_s"] < LIMIT_S else 1


if __name__ == "__main__":
    sys.exit(main())
