"""One sweep point, run on a Dask worker (or anywhere): the resolved case in, one row of figures out.

The physics is the CLI's: `core.solvers.modes_of` (modes), `build_system` + `static` (static),
`core.flutter.sweep` with the CLI's system builder (flutter), `simulate` (simulate, the aero node's
partitioned coupling in process by default, as `strainbeam simulate`).  A point that fails (bad case,
no convergence, anything raised) comes back as a row with status "failed" and the error text; it never
raises, so one bad point does not stop a sweep and is not retried as if a worker had been lost.

Figures per kind (columns of results.parquet):
    modes     frequency_hz_<i>, label_<i> for i = 1..count
    static    tip_x, tip_y, tip_z (displacement, m, in G), iterations, <gauge>_strain
    flutter   every scalar field of core.flutter's result (flutter_speed, flutter_frequency_hz,
              divergence_speed, ...), speeds
    simulate  steps, t_end, tip_z_max (outputs: tip); lco_amplitude, lco_frequency_hz, lco_mean (lco:
              the vertical tip displacement from t = settle on); <gauge>_strain_peak and
              <gauge>_strain_increment_peak (gauges: noise-free readings, max |e| and max |e - e(0)|)
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import socket
import time
import traceback

import numpy as np


def _case(task):
    from ..io.case_data import case_from_yaml

    return case_from_yaml(task["case_yaml"], f"sweep point {task['hash'][:12]}")


def _system(case, o):
    from ..cli import _system as cli_system

    return cli_system(case, argparse.Namespace(modes=o.get("modes"), about=o.get("about")))


def _gauge_series(case, system, eps_rows) -> dict[str, np.ndarray]:
    from ..core import sensors

    asm = system.asm
    lengths = [m.length for m in asm.structure.members]
    elements = [m.elements for m in asm.structure.members]
    if not case.gauges or not len(eps_rows):
        return {}
    rows = np.array([sensors.true_readings(case.gauges, [e[sl] for sl in asm.eps_slices], lengths, elements)
                     for e in eps_rows])
    return {g.name: rows[:, i] for i, g in enumerate(case.gauges)}


def _modes(case, o, keep):
    from ..core.solvers import modes_of

    about = o.get("about") or case.modal.about
    m = modes_of(case, about=about, count=o["count"])
    fig = {}
    for i, (f, lab) in enumerate(zip(m.frequencies_hz, m.labels), start=1):
        fig[f"frequency_hz_{i}"] = float(f)
        fig[f"label_{i}"] = str(lab)
    return fig, ({"frequencies_hz": np.asarray(m.frequencies_hz), "labels": np.asarray(m.labels)} if keep else None)


def _static(case, o, keep):
    from ..core import structure as stc
    from ..core.solvers import static

    system, _, _ = _system(case, o)
    res = static(system, case.static)
    asm = system.asm
    tip = asm.tip_node(case.tip_member)
    d = res.kin.p[tip] - stc.kinematics(asm, asm.eps0).p[tip]
    fig = {"tip_x": float(d[0]), "tip_y": float(d[1]), "tip_z": float(d[2]), "iterations": int(res.iterations),
           "residual": float(res.residual)}
    for name, e in _gauge_series(case, system, [res.eps]).items():
        fig[f"{name}_strain"] = float(e[0])
    return fig, ({"nodes": res.kin.p, "eps": res.eps} if keep else None)


def _flutter(case, o, keep):
    from ..core import flutter

    if case.aero is None:
        raise ValueError("aero: the case has no aero section; flutter needs aerodynamics")
    if case.structure.boundary != "clamped":
        raise ValueError("structure.boundary: flutter is implemented for clamped structures")
    about = o.get("about") or "undeformed"
    speeds = np.asarray(o["speeds"]) if o.get("speeds") else np.linspace(0.5, 1.6, 23) * case.aero.speed
    res = flutter.sweep(case, speeds, about=about, build=lambda c: _system(c, o))
    fig = {"speeds": f"{speeds[0]:g}:{speeds[-1]:g}:{len(speeds)}"}
    for f in dataclasses.fields(res):  # whatever the flutter report carries, but the per-speed roots
        v = getattr(res, f.name)
        if f.name == "sweep":
            continue
        if v is None or isinstance(v, (bool, int, float, str, np.floating, np.integer)):
            fig[f.name] = v.item() if isinstance(v, np.generic) else v
    kept = None
    if keep:
        kept = {"speeds": np.array([r.speed for r in res.sweep]),
                "tip_displacement": np.array([r.tip_displacement for r in res.sweep])}
        for r in res.sweep:
            kept[f"eigenvalues_{r.speed:g}"] = r.eigenvalues
    return fig, kept


def _simulate(case, o, keep):
    from ..core.solvers import simulate

    duration = o.get("duration") or case.transient.duration
    dt = o.get("dt") or case.transient.dt
    if dt > duration:
        raise ValueError(f"run.dt {dt:g} s is longer than the duration {duration:g} s")
    system, _, _ = _system(case, o)
    if case.aero is not None and o.get("aero", "node") == "node":
        from ..core.aero import partitioned
        from ..core.integrators import generalized_alpha as ga

        system, _server = partitioned.in_process(system, ga.AlphaParams.of(case.transient))
    res = simulate(case, system, duration, dt, record_nodes=False)
    t = np.asarray(res.t, float)
    z = np.asarray(res.tip_displacement, float).reshape(-1, 3)[:, 2]
    outs = o.get("outputs") or ["tip", "lco", "gauges"]
    fig: dict = {"steps": int(res.steps), "t_end": float(t[-1]) if len(t) else 0.0}
    if "tip" in outs:
        fig["tip_z_max"] = float(np.max(np.abs(z))) if len(z) else None
    if "lco" in outs:
        settle = o.get("settle")
        settle = 0.5 * duration if settle is None else settle
        w = t >= settle
        fig.update(lco_amplitude=None, lco_mean=None, lco_frequency_hz=None)
        if w.sum() >= 3:
            zw, tw = z[w], t[w]
            fig["lco_amplitude"] = float(0.5 * (zw.max() - zw.min()))
            fig["lco_mean"] = float(zw.mean())
            up = np.nonzero((zw[:-1] < zw.mean()) & (zw[1:] >= zw.mean()))[0]
            if len(up) >= 2:  # upward crossings of the mean, interpolated
                tc = tw[up] + (zw.mean() - zw[up]) / (zw[up + 1] - zw[up]) * (tw[up + 1] - tw[up])
                fig["lco_frequency_hz"] = float((len(tc) - 1) / (tc[-1] - tc[0]))
    gauges = _gauge_series(case, system, res.eps) if "gauges" in outs else {}
    for name, e in gauges.items():
        fig[f"{name}_strain_peak"] = float(np.max(np.abs(e)))
        fig[f"{name}_strain_increment_peak"] = float(np.max(np.abs(e - e[0])))
    kept = None
    if keep:
        kept = {"t": t, "tip_displacement": np.asarray(res.tip_displacement, float)}
        kept.update({f"gauge_{k}": v for k, v in gauges.items()})
    if res.error:
        raise _PartialRun(res.error, fig, kept)
    return fig, kept


class _PartialRun(Exception):
    """A transient that stopped early: its error, with the figures of the part that ran."""

    def __init__(self, error, figures, kept):
        super().__init__(error)
        self.figures, self.kept = figures, kept


RUNNERS = {"modes": _modes, "static": _static, "flutter": _flutter, "simulate": _simulate}


def run_point(task: dict) -> dict:
    """{"hash", "kind", "options", "case_yaml", "keep"} -> a row: figures, status ("ok" / "failed"),
    error, wall_time_s, cpu_time_s, worker (host:pid) and, with keep, "kept" (arrays of the full output)."""
    t0, c0 = time.perf_counter(), time.process_time()
    row = {"hash": task["hash"], "status": "ok", "error": None}
    kept = None
    try:
        case = _case(task)
        fig, kept = RUNNERS[task["kind"]](case, task["options"], task.get("keep", False))
        row.update(fig)
    except _PartialRun as e:
        row.update(e.figures)
        kept = e.kept
        row.update(status="failed", error=f"stopped early: {e}")
    except Exception as e:  # noqa: BLE001 - every failure becomes the point's error text
        msg = " ".join(str(e).split()) or type(e).__name__
        where = traceback.extract_tb(e.__traceback__)[-1]
        row.update(status="failed", error=f"{type(e).__name__}: {msg} ({os.path.basename(where.filename)}:"
                                          f"{where.lineno})")
    row["wall_time_s"] = time.perf_counter() - t0
    row["cpu_time_s"] = time.process_time() - c0  # below wall_time_s when the worker shares its core
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    if kept is not None:
        row["kept"] = kept
    return row
