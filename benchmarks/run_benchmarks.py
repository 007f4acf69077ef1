#!/usr/bin/env python
"""Wall-clock benchmarks of the paper's Table 3 and Table 4 transients, plus the
time-step convergence study behind the default dt of the cantilever case.

    .venv/bin/python benchmarks/run_benchmarks.py [--repeats N] [--quick] [--json OUT]
                                                  [--lco [--lco-duration T]]

Cases (Su & Cesnik, strain-based modal approach):
  * Table 3: cantilever_1m (20 elements), FEM and modal with 1/2/3 flat-bending modes.
  * Table 4: free_beam_6m (24 elements + 6 rigid-body DOF), FEM and modal with
    1/2/3 symmetric flat-bending modes.
  * Table 9 (only with --lco, long): the limit-cycle oscillation of hale_wing_aero
    (20 elements, 20 strips x 6 Peters inflow states, 25 m/s, from the static
    aeroelastic state), FEM and modal with the first 4/7/9/15 modes about the
    undeformed shape (paper Table 8), --lco-duration s of simulated time (default 100,
    the paper's).

Each run is `load_case` + `solvers.build_system(case, modes=k)` +
`solvers.simulate(case, system, record_nodes=False)`; only `simulate` is timed, after an
untimed two-step run of the same system (compiled kernels loaded or compiled before timing).
The wall time is the median of --repeats runs (default 3 for Tables 3-4, 1 for the
LCO group unless --repeats is given).  --quick: one run of 0.2 s simulated time per
solver of Tables 3-4 and no dt-convergence study (the LCO group keeps --lco-duration).

Issue 9 sections (benchmarks/speed.py): the OpenSeesPy peer of the cantilever (own Python 3.12
venv, created on demand; runs alternated with ours; tip peaks vs a converged reference), modal vs
FEM, start-up of a whole CLI process (cold / warm numba cache, import time), cost growth at
10-160 elements, the HALE wing at 20 and 40 elements.  Flags: --no-opensees,
--refresh-reference, --hale-duration T, --skip startup growth hale dt.

See benchmarks/README.md for the columns and the caveats of the paper comparison.
"""
from __future__ import annotations

import os

# Before numpy is imported, as the CLI does: the matrices are small (<= 102 x 102),
# threaded BLAS only adds overhead and makes timings noisy.
os.environ["OPENBLAS_NUM_THREADS"] = "1"

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from strainbeam_ros.config import load_case  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
import speed  # noqa: E402  (issue 9: OpenSeesPy peer, start-up, cost growth, HALE wing)

# Paper CPU times (s) on "a PC with dual core at 2.26 GHz and 4 GB memory".
PAPER = {
    "cantilever_1m": {"table": "Table 3", "cpu_s": {None: 434.0, 1: 323.0, 2: 328.0, 3: 329.0},
                      "dof": {None: "80", 1: "1", 2: "2", 3: "3"}},
    "free_beam_6m": {"table": "Table 4", "cpu_s": {None: 1150.0, 1: 720.0, 2: 1050.0, 3: 1080.0},
                     "dof": {None: "96+6", 1: "1+6", 2: "2+6", 3: "3+6"}},
}
SOLVERS = (None, 1, 2, 3)  # None = FEM, k = modal with k modes

# Paper Table 9: the 100 s LCO of the highly flexible wing, 20 strips x 6 inflow states = 120
# aerodynamic states; modes about the undeformed shape (Table 8 cases 1-5).
LCO_CASE = "hale_wing_aero"
LCO_SOLVERS = (None, 4, 7, 9, 15)
LCO_PAPER = {"table": "Table 9", "duration_s": 100.0,
             "cpu_s": {None: 3.09e4, 4: 3.29e4, 7: 3.35e4, 9: 3.40e4, 15: 3.56e4},
             "dof": {None: "80+120", 4: "4+120", 7: "7+120", 9: "9+120", 15: "15+120"}}
LCO_PAPER_MAX_TIP_SPEED = 6.27  # m/s, paper Figs. 19 and 22 (FEM)

CAVEATS = [
    "Table 3 (cantilever): the paper gives neither the simulated duration nor the time step. "
    "We use the case defaults, dt = 1 ms and 1 s of simulated time.",
    "Table 4 (free beam): dt = 2.5 ms is the paper's; the 1 s simulated duration is ours "
    "(the paper does not state it).",
    "paper/ours = paper CPU time / our median wall time. It assumes the paper simulated the same "
    "duration at the same dt (unknown for Table 3, duration unknown for Table 4), and it compares "
    "a 2010-era 2.26 GHz dual-core PC running UM/NAST with this machine running this code (Python, numpy/scipy "
    "with single-threaded BLAS, numba-compiled step kernels where the core has them). Read it as an order of "
    "magnitude, not a speed-up claim.",
]
LCO_CAVEATS = [
    "Table 9 (LCO): 100 s simulated is the paper's (III.E); the paper does not state its time step, "
    "we use the case's dt = 0.01 s. The timed simulate includes the static aeroelastic solution the "
    "run starts from (transient.initial = static) and the first-mode seed (transient.perturbation).",
    "Table 9 paper/ours: as above, an order of magnitude across two decades of hardware and two codes; "
    "the paper's modal runs are slower than its FEM run (nodal orientations recovered at every "
    "sub-iteration for the aerodynamic frames).",
]


def machine() -> dict:
    info = {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }
    try:
        import scipy

        info["scipy"] = scipy.__version__
    except ImportError:  # pragma: no cover
        pass
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        info["load_average_at_start"] = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        pass
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", "strainbeam_ros"],
                               capture_output=True, text=True, check=True).stdout.strip()
        info["git"] = rev + (" (strainbeam_ros/ has uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        pass
    return info


def solver_name(k) -> str:
    return "FEM" if k is None else f"modal {k}"


def _timed(case, k, repeats: int, duration: float, about: str | None = None, between=None):
    """Build the system, then time `simulate` `repeats` times; returns the common row fields and the last result.
    `between()`, if given, runs after each timed run (the OpenSeesPy peer: runs alternated ours/theirs)."""
    t0 = time.perf_counter()
    system, modes, idx = solvers.build_system(case, modes=k, about=about)
    setup_s = time.perf_counter() - t0
    dt = case.transient.dt
    speed.warm_up(case, system, dt)
    walls, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = solvers.simulate(case, system, duration=duration, dt=dt, record_nodes=False)
        walls.append(time.perf_counter() - t0)
        if res.error:
            break
        if between is not None:
            between()
    wall = statistics.median(walls)
    it = np.asarray(res.iterations[1:], float)  # iterations[0] belongs to the initial state
    simulated = res.steps * dt
    row = {
        "case": case.name,
        "solver": solver_name(k),
        "dof_elastic": int(system.nq),
        "dt_s": dt,
        "duration_s": simulated,
        "steps": int(res.steps),
        "elements": int(sum(m.elements for m in case.structure.members)),
        "repeats": len(walls),
        "wall_s": wall,
        "wall_all_s": walls,
        "setup_s": setup_s,
        "steps_per_s": res.steps / wall if wall > 0 else float("inf"),
        "ms_per_step": 1e3 * wall / res.steps if res.steps else float("nan"),
        "real_time_factor": simulated / wall if wall > 0 else float("inf"),
        "iterations_mean": float(it.mean()) if it.size else float("nan"),
        "iterations_median": float(np.median(it)) if it.size else float("nan"),
        "iterations_max": int(it.max()) if it.size else 0,
        "error": res.error,
    }
    if modes is not None:
        row["mode_numbers"] = [int(i) + 1 for i in idx]
        row["mode_frequencies_hz"] = [round(float(modes.frequencies_hz[i]), 4) for i in idx]
        row["mode_labels"] = [modes.labels[i] for i in idx]
    return row, system, res


def bench_one(case, k, repeats: int, duration: float, between=None) -> dict:
    """Time `simulate` for one solver; the paper ratio is taken at the case's full duration
    (under --quick the wall time is scaled linearly from the short run)."""
    row, system, res = _timed(case, k, repeats, duration, between=between)
    wall, simulated = row["wall_s"], row["duration_s"]
    paper = PAPER[case.name]
    cpu = paper["cpu_s"][k]
    at_case = wall * case.transient.duration / simulated if simulated > 0 else float("nan")
    row.update({
        "table": paper["table"],
        "dof_rigid": int(system.n_body),
        "dof": int(system.nq + system.nu),
        "paper_dof": paper["dof"][k],
        "paper_cpu_s": cpu,
        # per equal simulated time: our wall time scaled to the case's own duration (1 s)
        "wall_at_case_duration_s": at_case,
        "paper_over_ours": cpu / at_case if wall > 0 and simulated > 0 else float("inf"),
    })
    # accuracy side-products (paper Fig. 4 and Fig. 10 quantities) of the last run
    dz = np.asarray(res.tip_displacement)[:, 2]
    row["tip_dz_max_m"], row["tip_dz_min_m"] = float(dz.max()), float(dz.min())
    row["_tip_dz"] = dz
    row["_t"] = np.asarray(res.t)
    if system.n_body:
        row["body_vz_absmax_mps"] = float(np.abs(np.asarray(res.body_velocity)[:, 2]).max())
    return row


def bench_lco(case, k, repeats: int, duration: float) -> dict:
    """Time the LCO transient (paper Table 9) for one solver: FEM (k = None) or the first k modes
    about the undeformed shape (Table 8).  The paper ratio is taken at the paper's 100 s (a shorter
    run's wall time is scaled linearly)."""
    row, system, res = _timed(case, k, repeats, duration, about="undeformed")
    wall, simulated = row["wall_s"], row["duration_s"]
    cpu = LCO_PAPER["cpu_s"][k]
    at_paper = wall * LCO_PAPER["duration_s"] / simulated if simulated > 0 else float("nan")
    t = np.asarray(res.t)
    d = np.asarray(res.tip_displacement)
    v = np.asarray(res.tip_velocity)
    late = t >= t[-1] - 0.15 * (t[-1] - t[0])  # last 15 % of the run (85-100 s for the paper's 100 s)
    row.update({
        "table": LCO_PAPER["table"],
        "dof_aero": int(system.n_inflow),
        "paper_dof": LCO_PAPER["dof"][k],
        "paper_cpu_s": cpu,
        "wall_at_paper_duration_s": at_paper,
        "paper_over_ours": cpu / at_paper if at_paper > 0 else float("inf"),
        "tip_dz_late_min_m": float(d[late, 2].min()),
        "tip_dz_late_max_m": float(d[late, 2].max()),
        "tip_speed_max_mps": float(np.linalg.norm(v, axis=1).max()),
        "tip_vz_absmax_mps": float(np.abs(v[:, 2]).max()),
    })
    return row


def _columns(columns, rows) -> str:
    """Fixed-width table: columns are (title, width, cell(row) -> str); errors are appended per row."""
    head = "".join(f"{t:<{w}}" if i < 3 else f"{t:>{w}}" for i, (t, w, _) in enumerate(columns))
    out = [head, "-" * len(head)]
    for r in rows:
        line = "".join(f"{f(r):<{w}}" if i < 3 else f"{f(r):>{w}}" for i, (_, w, f) in enumerate(columns))
        out.append(line + (f"  ERROR: {r['error']}" if r["error"] else ""))
    return "\n".join(out)


def _iters(r) -> str:
    return f"{r['iterations_mean']:.2f}/{r['iterations_median']:.0f}"


def fmt_lco(rows) -> str:
    return _columns([
        ("table", 8, lambda r: r["table"]), ("case", 16, lambda r: r["case"]), ("solver", 10, lambda r: r["solver"]),
        ("DOF (el+aero)", 14, lambda r: f"{r['dof_elastic'] + r['dof_aero']} ({r['dof_elastic']}+{r['dof_aero']})"),
        ("paper DOF", 10, lambda r: str(r["paper_dof"])), ("dt [s]", 8, lambda r: f"{r['dt_s']:.3g}"),
        ("T [s]", 7, lambda r: f"{r['duration_s']:.4g}"), ("steps", 7, lambda r: f"{r['steps']:d}"),
        ("wall [s]", 10, lambda r: f"{r['wall_s']:.2f}"), ("ms/step", 9, lambda r: f"{r['ms_per_step']:.3f}"),
        ("RTF", 8, lambda r: f"{r['real_time_factor']:.3f}"),
        ("it/step", 9, _iters), ("paper [s]", 10, lambda r: f"{r['paper_cpu_s']:.3g}"),
        ("paper/ours", 11, lambda r: f"{r['paper_over_ours']:.1f}"),
    ], rows)


def fmt_lco_accuracy(rows) -> str:
    out = [f"{'solver':<10}{'tip dz, last 15 % [m]':>24}{'max |v_tip| [m/s]':>19}{'max |v_tip,z| [m/s]':>21}"]
    for r in rows:
        rng = f"{r['tip_dz_late_min_m']:.3f} .. {r['tip_dz_late_max_m']:.3f}"
        out.append(f"{r['solver']:<10}{rng:>24}{r['tip_speed_max_mps']:>19.3f}{r['tip_vz_absmax_mps']:>21.3f}")
    return "\n".join(out)


def dt_convergence(case, dts=(0.5e-3, 1e-3, 2e-3), ref_dt=0.25e-3) -> dict:
    """Cantilever FEM: max tip-displacement error of each dt against ref_dt, relative to the peak."""
    system, _, _ = solvers.build_system(case)
    duration = case.transient.duration

    def run(dt):
        t0 = time.perf_counter()
        r = solvers.simulate(case, system, duration=duration, dt=dt, record_nodes=False)
        if r.error:
            raise RuntimeError(f"dt = {dt}: {r.error}")
        return np.asarray(r.tip_displacement), time.perf_counter() - t0

    ref, ref_wall = run(ref_dt)
    peak_z = np.abs(ref[:, 2]).max()
    peak_x = np.abs(ref[:, 0]).max()
    peak_n = np.linalg.norm(ref, axis=1).max()
    rows = []
    for dt in dts:
        stride = int(round(dt / ref_dt))
        d, wall = run(dt)
        r = ref[::stride][: len(d)]
        e = d - r
        rows.append({
            "dt_s": dt,
            "wall_s": wall,
            "err_vertical_rel": float(np.abs(e[:, 2]).max() / peak_z),
            "err_axial_rel": float(np.abs(e[:, 0]).max() / peak_x),
            "err_norm_rel": float(np.linalg.norm(e, axis=1).max() / peak_n),
        })
    for a, b in zip(rows, rows[1:]):  # observed order between consecutive dts
        b["observed_order"] = float(np.log(b["err_norm_rel"] / a["err_norm_rel"]) / np.log(b["dt_s"] / a["dt_s"]))
    return {"case": case.name, "solver": "FEM", "duration_s": duration, "reference_dt_s": ref_dt,
            "reference_wall_s": ref_wall, "peak_vertical_m": float(peak_z), "peak_axial_m": float(peak_x),
            "rows": rows}


def add_peak_differences(rows) -> None:
    """Accuracy against the FEM run of the same case.

    Cantilever: relative difference of the extreme tip dz values (the paper's "discrepancies
    at the peak values", Fig. 4), computed as in tests/core/test_transient.py.
    Free beam: relative difference of the max |vertical velocity| of the body-frame origin (Fig. 10).
    """
    fem = {r["case"]: r for r in rows if r["solver"] == "FEM"}
    for r in rows:
        ref = fem.get(r["case"])
        r["diff_vs_fem"] = None
        if ref is None or ref.get("error") or r.get("error"):
            continue
        if "body_vz_absmax_mps" in r:
            r["diff_vs_fem"] = abs(r["body_vz_absmax_mps"] - ref["body_vz_absmax_mps"]) / ref["body_vz_absmax_mps"]
        else:
            a, b = r["_tip_dz"], ref["_tip_dz"]
            if len(a) == len(b):
                r["diff_vs_fem"] = float(max(abs(a.max() - b.max()) / abs(b.max()),
                                             abs(a.min() - b.min()) / abs(b.min())))
    for r in rows:
        r.pop("_tip_dz", None)
        r.pop("_t", None)


def fmt_accuracy(rows) -> str:
    out = [f"{'case':<15}{'solver':<9}{'tip dz max [m]':>15}{'tip dz min [m]':>15}{'max |v_Bz| [m/s]':>18}"
           f"{'diff vs FEM':>13}  (of)"]
    for r in rows:
        d = r.get("diff_vs_fem")
        d = "-" if d is None else f"{100 * d:.2f} %"
        vb = f"{r['body_vz_absmax_mps']:.3f}" if "body_vz_absmax_mps" in r else "-"
        of = "max |v_Bz|" if "body_vz_absmax_mps" in r else "tip dz peaks"
        out.append(f"{r['case']:<15}{r['solver']:<9}{r['tip_dz_max_m']:>15.5f}{r['tip_dz_min_m']:>15.5f}{vb:>18}"
                   f"{d:>13}  {of}")
    return "\n".join(out)


def fmt_table(rows) -> str:
    return _columns([
        ("table", 8, lambda r: r["table"]), ("case", 15, lambda r: r["case"]), ("solver", 9, lambda r: r["solver"]),
        ("DOF (el+rig)", 13, lambda r: f"{r['dof']} ({r['dof_elastic']}+{r['dof_rigid']})"),
        ("paper DOF", 10, lambda r: str(r["paper_dof"])), ("dt [ms]", 9, lambda r: f"{1e3 * r['dt_s']:.3g}"),
        ("T [s]", 7, lambda r: f"{r['duration_s']:.3g}"), ("steps", 7, lambda r: f"{r['steps']:d}"),
        ("wall [s]", 10, lambda r: f"{r['wall_s']:.2f}"), ("ms/step", 9, lambda r: f"{r['ms_per_step']:.3f}"),
        ("RTF", 8, lambda r: f"{r['real_time_factor']:.3f}"), ("it/step", 9, _iters),
        ("paper [s]", 10, lambda r: f"{r['paper_cpu_s']:.0f}"), ("paper/ours", 11, lambda r: f"{r['paper_over_ours']:.1f}"),
        ("OpenSees/ours", 14, lambda r: f"{r['opensees_over_ours']:.2f}" if r.get("opensees_over_ours") else "-"),
    ], rows)


def fmt_modal_speedup(rows) -> str:
    """Wall time of the case's FEM run / each modal run of the same case and dt (issue 9: 3 modes >= 3x)."""
    fem = {r["case"]: r for r in rows if r["solver"] == "FEM"}
    out = ["modal vs FEM, same case and dt (FEM wall / modal wall; > 1: the modal solution is faster):"]
    for name in dict.fromkeys(r["case"] for r in rows):
        ref = fem.get(name)
        cells = [f"{r['solver']} {ref['wall_s'] / r['wall_s']:.2f}x" for r in rows
                 if r["case"] == name and r["solver"] != "FEM" and ref and r["wall_s"] > 0]
        out.append(f"  {name:<15}" + ", ".join(cells))
    can = [r for r in rows if r["case"] == "cantilever_1m" and r["solver"] == "modal 3"]
    if can and "cantilever_1m" in fem:
        x = fem["cantilever_1m"]["wall_s"] / can[0]["wall_s"]
        out.append(f"  issue 9 target: cantilever_1m modal 3 >= {speed.TARGETS['modal3_vs_fem']:g}x faster than FEM: "
                   f"{x:.2f}x, {'reached' if x >= speed.TARGETS['modal3_vs_fem'] else 'not reached'}")
    return "\n".join(out)


def fmt_convergence(c) -> str:
    out = [f"time-step convergence: {c['case']} {c['solver']}, {c['duration_s']:g} s simulated, "
           f"reference dt = {1e3 * c['reference_dt_s']:g} ms (wall {c['reference_wall_s']:.1f} s); "
           f"peak |tip dz| = {c['peak_vertical_m']:.4f} m, peak |tip dx| = {c['peak_axial_m']:.4f} m",
           "max over t of |d(t) - d_ref(t)| / peak |d_ref|:",
           f"{'dt [ms]':>8}{'vertical':>12}{'axial':>12}{'|vector|':>12}{'order':>8}{'wall [s]':>10}"]
    for r in c["rows"]:
        order = f"{r['observed_order']:.2f}" if "observed_order" in r else "-"
        out.append(f"{1e3 * r['dt_s']:>8.3g}{r['err_vertical_rel']:>12.2e}{r['err_axial_rel']:>12.2e}"
                   f"{r['err_norm_rel']:>12.2e}{order:>8}{r['wall_s']:>10.1f}")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=None,
                    help="timed runs per solver; the median is reported (default 3; 1 for the --lco group)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke test, well under a minute: 1 run of 0.2 s per Table 3-4 solver (3 alternated "
                         "with OpenSeesPy for the cantilever FEM), no dt study, no cold start, short growth and "
                         "HALE runs")
    ap.add_argument("--json", metavar="OUT", help="also write the results as JSON to OUT")
    ap.add_argument("--lco", action="store_true",
                    help="also time the paper's Table 9: the hale_wing_aero LCO, FEM and 4/7/9/15 modes "
                         "(long: minutes per solver at the default duration)")
    ap.add_argument("--lco-duration", type=float, default=LCO_PAPER["duration_s"], metavar="T",
                    help="simulated time of each LCO run, s (default 100, the paper's)")
    ap.add_argument("--no-opensees", action="store_true", help="skip the OpenSeesPy peer (and its venv)")
    ap.add_argument("--refresh-reference", action="store_true",
                    help="recompute the converged cantilever reference (80 el., dt 0.25 ms) instead of the cached one")
    ap.add_argument("--hale-duration", type=float, default=None, metavar="T",
                    help="simulated time of the HALE wing runs (20 and 40 el.), s (default 5; 1 under --quick; "
                         "100 = the case's full run)")
    ap.add_argument("--skip", nargs="*", default=[], choices=("startup", "growth", "hale", "dt"),
                    help="sections to leave out")
    args = ap.parse_args(argv)
    if args.repeats is not None and args.repeats < 1:
        ap.error("--repeats must be >= 1")
    if not args.lco_duration > 0:
        ap.error("--lco-duration must be positive")
    hale_duration = args.hale_duration if args.hale_duration is not None else (1.0 if args.quick else 5.0)
    if not hale_duration > 0:
        ap.error("--hale-duration must be positive")
    repeats = 1 if args.quick else (3 if args.repeats is None else args.repeats)
    lco_repeats = 1 if (args.quick or args.repeats is None) else args.repeats
    peer_repeats = max(3, repeats)  # alternated ours/theirs, median of >= 3 even under --quick

    mach = machine()
    print("strainbeam_ros benchmarks: paper Table 3 (cantilever_1m) and Table 4 (free_beam_6m), the OpenSeesPy peer, "
          "start-up, cost growth, the HALE wing" + (f", Table 9 ({LCO_CASE} LCO)" if args.lco else ""))
    print("machine: " + ", ".join(f"{k} {v}" for k, v in mach.items()))
    print(f"mode: {'quick (1 run, 0.2 s simulated, no dt study, no cold start)' if args.quick else f'full (median of {repeats} runs)'}"
          + (f"; LCO: {lco_repeats} run{'s' if lco_repeats != 1 else ''} of {args.lco_duration:g} s per solver"
             if args.lco else ""))
    print()
    sys.stdout.flush()

    # the OpenSeesPy peer: its venv (created on demand) and the converged reference
    peer_py, peer_skip, ref, peer_runs = None, None, None, []
    if args.no_opensees:
        peer_skip = "--no-opensees"
    else:
        peer_py, peer_skip = speed.opensees_python()
        peer_skip = peer_skip or None
    try:
        ref = speed.reference(refresh=args.refresh_reference, allow_compute=not args.quick)
    except RuntimeError as e:
        print(f"note: no converged reference: {e}")

    rows, peer = [], None
    for name in ("cantilever_1m", "free_beam_6m"):
        case = load_case(ROOT / "config" / "cases" / f"{name}.yaml")
        duration = 0.2 if args.quick else case.transient.duration
        for k in SOLVERS:
            between, n = None, repeats
            if name == "cantilever_1m" and k is None and peer_py:
                spec = speed.opensees_spec(case, duration=duration)

                def between(spec=spec):
                    peer_runs.append(speed.run_opensees(peer_py, spec))
                    print(f"  {'OpenSeesPy':<14} {'20 el.':<8} wall {peer_runs[-1]['wall_s']:7.2f} s  "
                          f"(process {peer_runs[-1]['process_s']:.2f} s)", file=sys.stderr, flush=True)
                n = peer_repeats
            try:
                r = bench_one(case, k, n, duration, between=between)
            except RuntimeError as e:  # an OpenSees run failed: time ours alone
                peer_skip, peer_runs = f"OpenSeesPy run failed: {e}", []
                r = bench_one(case, k, repeats, duration)
            if between is not None and peer_runs:
                refined = []
                if not args.quick:  # accuracy context: the peer at 80 elements (one run, not alternated)
                    refined.append(speed.run_opensees(peer_py, speed.opensees_spec(
                        case, elements=speed.REFERENCE_ELEMENTS, duration=duration)))
                peer = speed.peer_summary(r, r["_t"], r["_tip_dz"], peer_runs, ref, refined)
                r["opensees_over_ours"] = peer["opensees_over_ours"]
            rows.append(r)
            print(f"  {r['case']:<14} {r['solver']:<8} wall {r['wall_s']:7.2f} s  (runs: "
                  f"{', '.join(f'{w:.2f}' for w in r['wall_all_s'])})", file=sys.stderr, flush=True)
    if peer is None:
        peer = {"skipped": peer_skip or "not run"}

    add_peak_differences(rows)
    print(fmt_table(rows))
    print()
    print("DOF: generalized coordinates nq (strains for FEM, modal amplitudes) + nu (6 body velocities, free beam).")
    print("wall: median over runs of solvers.simulate only (modes/assembly not included); ms/step = wall / steps; "
          "RTF = simulated s / wall s;")
    print("it/step: Newton sub-iterations per time step, mean/median over steps (each = one residual evaluation).")
    print("OpenSees/ours: OpenSeesPy's wall time / ours per simulated second, same problem, mesh and dt, runs alternated "
          f"(median of {peer_repeats} each); cantilever FEM only, see the peer section below.")
    for c in CAVEATS:
        print("note: " + c)
    if args.quick:
        print("note: --quick: paper/ours uses the 0.2 s wall time scaled linearly to the 1 s case duration.")
    for r in rows:
        if "mode_numbers" in r:
            print(f"modes used, {r['case']} {r['solver']}: #{r['mode_numbers']} at {r['mode_frequencies_hz']} Hz")
    can = next(r for r in rows if r["case"] == "cantilever_1m" and r["solver"] == "FEM")
    print(f"issue 9 target: cantilever_1m FEM >= {speed.TARGETS['cantilever_rtf']:g}x real time: RTF "
          f"{can['real_time_factor']:.3f}, {'reached' if can['real_time_factor'] >= speed.TARGETS['cantilever_rtf'] else 'not reached'}")
    print()
    print(fmt_modal_speedup(rows))
    print()
    print("accuracy side-products (paper Fig. 4: modal vs FEM peaks of the vertical tip displacement, "
          "1.4/0.3/0.1 % for 1/2/3 modes; Fig. 10: max mid-point vertical velocity 7.12 m/s):")
    print(fmt_accuracy(rows))
    print()
    print(speed.fmt_peer(peer))
    sys.stdout.flush()

    sections = {}
    if "startup" not in args.skip:
        print()
        sections["startup"] = speed.startup(cold_runs=0 if args.quick else repeats, warm_runs=repeats)
        print(speed.fmt_startup(sections["startup"]))
        sys.stdout.flush()
    if "growth" not in args.skip:
        print()
        sections["growth"] = speed.growth(repeats, 0.05 if args.quick else 0.2)
        print(speed.fmt_growth(sections["growth"]))
        sys.stdout.flush()
    if "hale" not in args.skip:
        print()
        hale_case = load_case(ROOT / "config" / "cases" / f"{LCO_CASE}.yaml")
        sections["hale"] = speed.hale(repeats, hale_duration)
        print(speed.fmt_hale(sections["hale"], hale_case.transient.duration))
        sys.stdout.flush()

    conv = None
    if not args.quick and "dt" not in args.skip:
        print()
        sys.stdout.flush()
        conv = dt_convergence(load_case(ROOT / "config" / "cases" / "cantilever_1m.yaml"))
        print(fmt_convergence(conv))

    lco_rows = []
    if args.lco:
        print()
        sys.stdout.flush()
        case = load_case(ROOT / "config" / "cases" / f"{LCO_CASE}.yaml")
        for k in LCO_SOLVERS:
            r = bench_lco(case, k, lco_repeats, args.lco_duration)
            lco_rows.append(r)
            print(f"  {r['case']:<14} {r['solver']:<8} wall {r['wall_s']:7.2f} s  (runs: "
                  f"{', '.join(f'{w:.2f}' for w in r['wall_all_s'])})", file=sys.stderr, flush=True)
        print(f"paper Table 9: LCO of {LCO_CASE} at {case.aero.speed:g} m/s, modes about the undeformed shape "
              f"(Table 8), from the static aeroelastic state")
        print(fmt_lco(lco_rows))
        print()
        print("DOF: elastic generalized coordinates nq (80 strains for FEM, or the number of modes) + aerodynamic "
              "states (system.n_inflow: strips x inflow states).")
        print("wall: solvers.simulate, including the initial static aeroelastic solution; RTF = simulated s / wall s; "
              "it/step: sub-iterations per step, mean/median.")
        print(f"paper/ours = paper CPU time / our wall time scaled to the paper's {LCO_PAPER['duration_s']:g} s"
              + (f" (from {args.lco_duration:g} s, linearly)" if args.lco_duration != LCO_PAPER["duration_s"] else "")
              + ". Target of issue 3: FEM at least 10x faster than real time (RTF >= 10).")
        for c in LCO_CAVEATS:
            print("note: " + c)
        for r in lco_rows:
            if "mode_numbers" in r:
                print(f"modes used, {r['case']} {r['solver']}: #{r['mode_numbers']} at {r['mode_frequencies_hz']} Hz")
        print()
        print(f"LCO side-products (paper Figs. 18-19: FEM max tip velocity {LCO_PAPER_MAX_TIP_SPEED} m/s; "
              "a developed LCO needs the full 100 s):")
        print(fmt_lco_accuracy(lco_rows))

    try:
        mach["load_average_at_end"] = [round(x, 2) for x in os.getloadavg()]
        print(f"\nload average at the end: {mach['load_average_at_end']} (at the start: {mach.get('load_average_at_start')}; "
              f"{os.cpu_count()} CPUs; the benchmark itself accounts for about 1, more means other work shared the machine)")
    except OSError:
        pass

    if args.json:
        out = {"machine": mach, "quick": args.quick, "repeats": repeats, "caveats": CAVEATS,
               "runs": rows, "opensees_peer": peer, "dt_convergence": conv, **sections}
        if args.lco:
            out["lco"] = {"case": LCO_CASE, "duration_s": args.lco_duration, "repeats": lco_repeats,
                          "caveats": LCO_CAVEATS, "runs": lco_rows}
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2, default=str) + "\n")
        print(f"\nJSON written to {args.json}")
    return 1 if any(r["error"] for r in rows + lco_rows) else 0


if __name__ == "__main__":
    sys.exit(main())
