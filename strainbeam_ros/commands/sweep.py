"""`strainbeam sweep SPEC.yaml`: the points of a sweep spec as tasks on a Dask cluster, results as Parquet.

    strainbeam sweep SPEC.yaml [--scheduler tcp://HOST:PORT | --scheduler-file FILE] [--workers N]
                               [--out DIR] [--keep runs] [--retries R]

Without --scheduler a LocalCluster of N single-threaded worker processes (default: the cores) runs on
127.0.0.1, dashboard included.  OUT (default runs/sweeps/<spec name>) gets results.parquet (one row per
point), spec.yaml and, with --keep runs, runs/<hash>.npz; a re-run with the same OUT runs only the points
not done.  Exit 0 when every point is done, 3 when some failed (their error is in the table), 2 for a
bad spec or option, 130 interrupted (the finished points are kept).  docs/sweeps.md.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from . import CommandError


def _count(text: str) -> int:
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if k < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {k}")
    return k


def add_parser(sub) -> None:
    sp = sub.add_parser("sweep", help="run a sweep spec (grids, lists, seeded draws over case keys) on Dask")
    sp.add_argument("spec", metavar="SPEC.yaml", help="sweep spec (docs/sweeps.md), e.g. config/sweeps/*.yaml")
    g = sp.add_mutually_exclusive_group()
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: a LocalCluster "
                        "on 127.0.0.1)")
    g.add_argument("--scheduler-file", default=None, metavar="FILE",
                   help="an existing Dask scheduler's scheduler file")
    sp.add_argument("--workers", type=_count, default=None, metavar="N",
                    help="worker processes of the local cluster (default: the machine's cores)")
    sp.add_argument("--out", default=None, metavar="DIR", help="results folder (default runs/sweeps/<name>)")
    sp.add_argument("--keep", choices=("runs",), default=None,
                    help="also keep every point's full output (OUT/runs/<hash>.npz)")
    sp.add_argument("--retries", type=_count, default=2, metavar="R",
                    help="re-runs of a task that raised on its worker (default 2)")


def run(args) -> int:
    from ..sweep.spec import SpecError, load_spec

    try:
        spec = load_spec(args.spec)
    except SpecError as e:
        raise CommandError(f"sweep: {e}") from None
    if args.workers is not None and (args.scheduler or args.scheduler_file):
        raise CommandError("sweep: --workers sizes the local cluster; an existing scheduler has its own workers")
    if args.workers == 0:
        raise CommandError("sweep: --workers must be at least 1")
    if args.scheduler_file and not Path(args.scheduler_file).is_file():
        raise CommandError(f"sweep: --scheduler-file {args.scheduler_file}: no such file")
    out = Path(args.out) if args.out else Path("runs") / "sweeps" / spec.name
    if out.exists() and not out.is_dir():
        raise CommandError(f"sweep: --out {out}: not a directory")

    from ..sweep import runner

    print(f"sweep:      {spec.name} ({spec.kind}, {len(spec.points)} points, case {spec.case_path})", flush=True)
    if runner.remaining(spec, out) == 0:  # a re-run of a finished sweep: no cluster to start or reach
        print("cluster:    none needed: every point is done", flush=True)
        try:
            rep = runner.run_sweep(spec, out, None)
        except OSError as e:
            raise CommandError(f"sweep: cannot write to {out}: {e.strerror or e}") from None
        return _report(spec, out, rep)
    try:
        ctx = runner.connect(args.scheduler, args.scheduler_file, args.workers)
        client, info = ctx.__enter__()
    except (OSError, TimeoutError) as e:
        where = args.scheduler or args.scheduler_file or "the local cluster"
        raise CommandError(f"sweep: cannot reach {where}: {' '.join(str(e).split())}") from None
    try:
        where = "LocalCluster" if info.kind == "local" else "scheduler"
        print(f"cluster:    {where} {info.scheduler}, {info.workers} worker{'s' if info.workers != 1 else ''}",
              flush=True)
        print(f"dashboard:  {info.dashboard or 'none'}", flush=True)
        warm = runner.load_kernels(client)
        print(f"kernels:    loaded on every worker in {warm:.1f} s", flush=True)
        bar = runner.Progress(len(spec.points), spec.name)
        try:
            rep = runner.run_sweep(spec, out, client, keep_runs=args.keep == "runs", retries=args.retries,
                                   progress=bar, info=info)
        except OSError as e:
            raise CommandError(f"sweep: cannot write to {out}: {e.strerror or e}") from None
        finally:
            bar.close()
    finally:
        ctx.__exit__(None, None, None)
    return _report(spec, out, rep)


def _report(spec, out, rep) -> int:
    from ..cli import EXIT_OK, EXIT_SOLVER, _error
    from ..sweep import runner

    print(f"points:     {rep.done_before} already done, {len(rep.ran)} run: {rep.ok} ok, {rep.failed} failed "
          f"({rep.wall_time_s:.1f} s)")
    print(f"results:    {out / runner.RESULTS}")
    if rep.failed:
        # a solver-kind failure (exit 3), reported here: under `python -m strainbeam_ros.cli` the CLI's
        # exception classes are __main__'s, not the ones this module could import
        first = next(r for r in rep.rows if r.get("status") != "ok")
        return _error(f"sweep {spec.name}: {rep.failed} of {rep.points} points failed (point {first['point']}: "
                      f"{first.get('error')}); see {out / runner.RESULTS}", EXIT_SOLVER)
    return EXIT_OK if rep.complete else EXIT_SOLVER
