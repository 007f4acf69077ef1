"""The client side of a sweep: a cluster, the points submitted as tasks, results.parquet kept current.

    with connect(workers=2) as (client, info):          # LocalCluster on 127.0.0.1
        report = run_sweep(load_spec("config/sweeps/x.yaml"), "runs/sweeps/x", client)

`connect(scheduler="tcp://127.0.0.1:8786")` or `connect(scheduler_file=...)` uses an existing cluster
instead.  Every point is one task (`tasks.run_point`) carrying its resolved case; its key holds the
point's hash.  A task whose worker is lost is rescheduled by the scheduler (up to
distributed.scheduler.allowed-failures times, then it is recorded failed with the KilledWorker error);
`retries` re-runs a task that raised on the worker outside the point's own error capture.  After every
finished point the whole table is rewritten (atomically) to OUT/results.parquet, so an interrupted sweep
keeps every finished point and a re-run with the same spec and OUT runs only the points not done.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from .spec import Point, Spec

RESULTS = "results.parquet"
SPEC_COPY = "spec.yaml"
RUNS = "runs"
META_KEY = b"strainbeam.sweep"
LOOPBACK = "127.0.0.1"


@dataclass
class ClusterInfo:
    kind: str  # "local" or "external"
    scheduler: str
    dashboard: str | None
    workers: int


@contextlib.contextmanager
def connect(scheduler: str | None = None, scheduler_file: str | None = None, workers: int | None = None,
            timeout: float = 60.0):
    """(client, ClusterInfo): an existing scheduler, or a LocalCluster of `workers` single-threaded worker
    processes (default: the machine's cores) with its scheduler, workers and dashboard on 127.0.0.1."""
    import logging

    from distributed import Client, LocalCluster

    cluster = None
    if scheduler or scheduler_file:
        client = Client(address=scheduler, scheduler_file=scheduler_file, timeout=timeout)
        kind = "external"
    else:
        n = workers or os.cpu_count() or 1
        # single-threaded BLAS in every worker (small dense matrices; the nanny's default too)
        cluster = LocalCluster(host=LOOPBACK, dashboard_address=f"{LOOPBACK}:0", n_workers=n,
                               threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                               env={"OPENBLAS_NUM_THREADS": "1"})
        client = Client(cluster, timeout=timeout)
        kind = "local"
    try:
        nw = len(client.scheduler_info().get("workers", {}))
        yield client, ClusterInfo(kind, client.scheduler.address, client.dashboard_link, nw)
    finally:
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


def load_kernels(client) -> float:
    """Load the compiled step kernels (numba's cache, next to the installed sources) in every worker
    before the first point, so no point's wall time includes it.  Returns the seconds it took."""
    t0 = time.perf_counter()
    client.run(_warm)
    return time.perf_counter() - t0


def _warm():
    from ..core.step.warmup import warmup

    return warmup()


@dataclass
class SweepReport:
    out: Path
    points: int
    done_before: int  # points skipped: already done in OUT
    ran: list[str] = field(default_factory=list)  # hashes submitted this time
    ok: int = 0
    failed: int = 0
    wall_time_s: float = 0.0
    rows: list[dict] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return self.ok + self.failed + self.done_before == self.points


def read_results(out) -> tuple[list[dict], dict]:
    """(rows, sweep metadata) of OUT/results.parquet; ([], {}) if there is none."""
    import pyarrow.parquet as pq

    f = Path(out) / RESULTS
    if not f.is_file():
        return [], {}
    t = pq.read_table(f)
    meta = json.loads((t.schema.metadata or {}).get(META_KEY, b"{}"))
    return t.to_pylist(), meta


def _metadata(spec: Spec, info: ClusterInfo | None) -> dict:
    return {"name": spec.name, "kind": spec.kind, "options": spec.options, "case": str(spec.case_path),
            "parameters": [{"key": p.key, "units": p.units, "random": p.random, "group": p.group}
                           for p in spec.parameters],
            "points": len(spec.points), "spec_yaml": spec.text}


def _write(out: Path, rows: list[dict], meta: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..io.results import _atomic_write

    names: list[str] = []
    for r in rows:
        names += [k for k in r if k not in names]
    cols = {}
    for k in names:
        vals = [r.get(k) for r in rows]
        try:
            cols[k] = pa.array(vals)
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed kinds of value: keep them readable as text
            cols[k] = pa.array([None if v is None else json.dumps(v) if not isinstance(v, str) else v
                                for v in vals])
    table = pa.table(cols).replace_schema_metadata({META_KEY: json.dumps(meta).encode()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    _atomic_write(out / RESULTS, sink.getvalue().to_pybytes())


def _param_value(v):
    return v if isinstance(v, (int, float, str, bool)) or v is None else json.dumps(v)


def _row(point: Point, result: dict) -> dict:
    row = {"point": point.index, "hash": point.hash, "kind": point.kind}
    row.update({k: _param_value(v) for k, v in point.params.items()})
    row.update({k: v for k, v in result.items() if k not in ("hash", "kept")})
    return row


def _keep(out: Path, h: str, kept: dict) -> None:
    import numpy as np

    from ..io.results import _atomic_write
    import io

    (out / RUNS).mkdir(exist_ok=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v) for k, v in kept.items()})
    _atomic_write(out / RUNS / f"{h}.npz", buf.getvalue())


class Progress:
    """points done / failed / ETA on one line of stderr, drawn only when stderr is a terminal."""

    def __init__(self, total: int, label: str, enabled: bool = True, width: int = 24):
        self.total, self.label, self.width = total, label, width
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.drawn = False

    def update(self, ok: int, failed: int, done_before: int = 0) -> None:
        if not self.enabled or self.total == 0:
            return
        n = ok + failed
        el = time.perf_counter() - self.t0
        ran = n - done_before  # the rate is this run's: points skipped as done cost nothing
        eta = f"eta {el * (self.total - n) / ran:6.1f} s" if ran > 0 else "eta    ? s"
        k = int(round(self.width * n / self.total))
        sys.stderr.write(f"\r{self.label} [{'#' * k}{'.' * (self.width - k)}] {n}/{self.total} "
                         f"({ok} ok, {failed} failed) {el:6.1f} s {eta}  ")
        sys.stderr.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _done(out) -> dict[str, dict]:
    """{point hash: row} of the points out/results.parquet holds as done (status ok)."""
    old, _ = read_results(out)
    return {r["hash"]: r for r in old if r.get("status") == "ok"}


def remaining(spec: Spec, out) -> int:
    """How many of `spec`'s points are not done in `out` (the ones run_sweep would submit)."""
    done = _done(out)
    return sum(1 for p in spec.points if p.hash not in done)


def run_sweep(spec: Spec, out, client, keep_runs: bool = False, retries: int = 2, progress: Progress | None = None,
              on_row=None, info: ClusterInfo | None = None) -> SweepReport:
    """Run the points of `spec` not yet done in `out` on `client`'s cluster; rows go to out/results.parquet
    as they finish.  `on_row(row)` is called after each row is written (an exception it raises stops the
    sweep like Ctrl-C: the remaining tasks are cancelled, the finished rows stay).  With every point done
    already, `client` is not used (it may be None)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    from ..io.results import _atomic_write

    _atomic_write(out / SPEC_COPY, spec.text.encode())
    meta = _metadata(spec, info)
    done = _done(out)
    rows: dict[int, dict] = {}
    by_hash: dict[str, list[Point]] = {}
    for p in spec.points:
        if p.hash in done:
            rows[p.index] = {**done[p.hash], "point": p.index,
                             **{k: _param_value(v) for k, v in p.params.items()}}
        else:
            by_hash.setdefault(p.hash, []).append(p)
    report = SweepReport(out, len(spec.points), len(rows))
    t0 = time.perf_counter()
    run_id = uuid.uuid4().hex[:8]

    def flush():
        report.rows = [rows[i] for i in sorted(rows)]
        _write(out, report.rows, meta)

    if not by_hash:
        flush()
        return report
    from distributed import as_completed

    futures = {}
    for h, pts in by_hash.items():
        task = {"hash": h, "kind": spec.kind, "options": spec.options, "case_yaml": pts[0].case_yaml,
                "keep": keep_runs}
        fut = client.submit(_run_point, task, key=f"sweep-point-{h}-{run_id}", pure=False, retries=retries)
        futures[fut] = h
        report.ran.append(h)
    pending = set(futures)
    try:
        for fut in as_completed(list(futures)):
            h = futures[fut]
            pending.discard(fut)
            try:
                res = fut.result()
            except Exception as e:  # noqa: BLE001 - lost worker (KilledWorker), cancelled, unpicklable...
                res = {"hash": h, "status": "failed", "error": f"{type(e).__name__}: {' '.join(str(e).split())}",
                       "wall_time_s": None, "worker": None}
            if res.get("kept") is not None:
                _keep(out, h, res["kept"])
            for p in by_hash[h]:
                rows[p.index] = _row(p, res)
                if res["status"] == "ok":
                    report.ok += 1
                else:
                    report.failed += 1
            fut.release()
            flush()
            if progress is not None:
                progress.update(report.ok + report.done_before, report.failed, report.done_before)
            if on_row is not None:
                for p in by_hash[h]:
                    on_row(rows[p.index])
    finally:
        if pending:
            with contextlib.suppress(Exception):
                client.cancel(list(pending), force=True)
        report.wall_time_s = time.perf_counter() - t0
        report.rows = [rows[i] for i in sorted(rows)]
    return report


def _run_point(task):
    # imported on the worker: the client never loads the physics for a sweep
    from .tasks import run_point

    return run_point(task)


def overhead_per_task(report: SweepReport, workers: int) -> float | None:
    """Seconds per task that were not a point's own computation: (workers x wall - sum of the points' wall
    times) / points run."""
    times = [r["wall_time_s"] for r in report.rows if r.get("hash") in set(report.ran) and r.get("wall_time_s")]
    if not times:
        return None
    return (workers * report.wall_time_s - math.fsum(times)) / len(times)
