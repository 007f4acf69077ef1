"""The speed sections of the benchmark harness (issue 9), imported by run_benchmarks.py.

* OpenSeesPy peer of the cantilever_1m transient: its own virtualenv
  (benchmarks/.venv-opensees, git-ignored, created on demand from
  benchmarks/opensees/requirements.lock with pyenv's Python 3.12), the model in
  benchmarks/opensees/cantilever.py run as a subprocess that times its own analysis loop.
  Skipped with a printed reason where it cannot be installed.
* Accuracy of both codes against a converged reference: our FEM at 80 elements and
  dt = 0.25 ms, cached in benchmarks/results/reference_cantilever_1m.json.
* Start-up: wall time of a whole `strainbeam simulate cantilever_1m --duration 0.01` process,
  cold (NUMBA_CACHE_DIR pointing at a fresh empty directory) and warm (the same directory
  again), and its import time (`python -X importtime`, sum of the self times).
* Cost growth: ms per step of the cantilever FEM at 10, 20, 40, 80, 160 elements and the
  least-squares exponent of log ms/step vs log elements from 20 up.
* The HALE wing (hale_wing_aero) FEM with embedded aerodynamics at dt = 10 ms, 20 and 40
  elements: ms per step of the marching (the initial static aeroelastic solution excluded).

Nothing here asserts a time: it measures medians and prints ratios.
"""
from __future__ import annotations

import glob
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"
OPENSEES_VENV = BENCH / ".venv-opensees"
OPENSEES_LOCK = BENCH / "opensees" / "requirements.lock"
OPENSEES_SCRIPT = BENCH / "opensees" / "cantilever.py"
REFERENCE_FILE = BENCH / "results" / "reference_cantilever_1m.json"
CASES = ROOT / "config" / "cases"

REFERENCE_ELEMENTS = 80
REFERENCE_DT = 0.25e-3
GROWTH_ELEMENTS = (10, 20, 40, 80, 160)
HALE_ELEMENTS = (20, 40)
STARTUP_ARGS = ("simulate", "cantilever_1m", "--duration", "0.01")

# issue 9's figures to reach (printed beside the measurement, never asserted)
TARGETS = {
    "cantilever_rtf": 3.0,          # cantilever FEM, 20 el., dt 1 ms: >= 3x real time
    "vs_opensees": 3.0,             # >= 3x faster per simulated second than OpenSeesPy
    "modal3_vs_fem": 3.0,           # modal 3 modes >= 3x faster than FEM
    "hale_rtf": 10.0,               # HALE LCO FEM embedded, dt 10 ms: >= 10x real time
    "growth_exponent": 1.3,         # 20 -> 160 elements: exponent <= 1.3
}


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# OpenSeesPy peer
# ---------------------------------------------------------------------------------------------

def _python312() -> str | None:
    found = sorted(glob.glob(os.path.expanduser("~/.pyenv/versions/3.12*/bin/python3.12")))
    if found:
        return found[-1]
    return shutil.which("python3.12")


def _lock_stamp() -> str:
    return hashlib.sha256(OPENSEES_LOCK.read_bytes()).hexdigest()


def opensees_python() -> tuple[str | None, str]:
    """The peer venv's interpreter, creating the venv if needed: (path, "") or (None, reason)."""
    py = OPENSEES_VENV / "bin" / "python"
    stamp = OPENSEES_VENV / ".lock-sha256"
    if py.exists() and stamp.exists() and stamp.read_text().strip() == _lock_stamp():
        return str(py), ""
    base = _python312()
    if base is None:
        return None, "no Python 3.12 found (~/.pyenv/versions/3.12*/bin/python3.12 or python3.12 on PATH); " \
                     "openseespy 3.8.0.0 has wheels for Python >= 3.12 only"
    log(f"  creating {OPENSEES_VENV} with {base} from {OPENSEES_LOCK.name} ...")
    shutil.rmtree(OPENSEES_VENV, ignore_errors=True)
    try:
        subprocess.run([base, "-m", "venv", str(OPENSEES_VENV)], check=True, capture_output=True, text=True)
        subprocess.run([str(py), "-m", "pip", "install", "--no-input", "--quiet", "--disable-pip-version-check",
                        "--no-deps", "-r", str(OPENSEES_LOCK)], check=True, capture_output=True, text=True,
                       timeout=900)
        subprocess.run([str(py), "-c", "import openseespy.opensees"], check=True, capture_output=True, text=True,
                       timeout=120)
    except subprocess.CalledProcessError as e:
        shutil.rmtree(OPENSEES_VENV, ignore_errors=True)
        tail = (e.stderr or e.stdout or "").strip().splitlines()[-1:] or ["(no output)"]
        return None, f"could not install the OpenSeesPy venv ({' '.join(map(str, e.cmd[:3]))} ...): {tail[0]}"
    except (OSError, subprocess.TimeoutExpired) as e:
        shutil.rmtree(OPENSEES_VENV, ignore_errors=True)
        return None, f"could not install the OpenSeesPy venv: {e}"
    stamp.write_text(_lock_stamp() + "\n")
    return str(py), ""


def opensees_spec(case, elements: int | None = None, dt: float | None = None,
                  duration: float | None = None) -> dict:
    """The peer's input, from the cantilever case: section, mass, rotary inertias, tip load."""
    (member,) = case.structure.members
    sec = member.section
    K = np.asarray(sec.stiffness, float)
    if np.count_nonzero(K - np.diag(np.diag(K))) or any(sec.cg):
        raise ValueError("the OpenSees peer needs an uncoupled section with the c.g. on the reference axis")
    (load,) = case.point_loads
    if load.follower or load.time.kind != "sine" or load.s != 1.0 or any(load.force[:2]) or any(load.moment):
        raise ValueError("the OpenSees peer models a dead vertical sine tip force only")
    return {
        "length": member.length, "elements": member.elements if elements is None else int(elements),
        "EA": K[0, 0], "GJ": K[1, 1], "EI_flat": K[2, 2], "EI_edge": K[3, 3],
        "mass": sec.mass, "I_torsion": sec.inertia[0], "I_flat": sec.inertia[1], "I_edge": sec.inertia[2],
        "force": load.force[2], "omega": load.time.frequency,
        "dt": case.transient.dt if dt is None else dt,
        "duration": case.transient.duration if duration is None else duration,
        "tol": 1e-8,
    }


def run_opensees(py: str, spec: dict) -> dict:
    """One peer run in its own process; its `wall_s` is the analysis loop only, `process_s` the whole process."""
    with tempfile.TemporaryDirectory(prefix="sb-opensees-") as d:
        out = Path(d) / "result.json"
        t0 = time.perf_counter()
        p = subprocess.run([py, str(OPENSEES_SCRIPT), str(out)], input=json.dumps(spec), text=True,
                           capture_output=True, timeout=1800,
                           env=dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1"))
        process_s = time.perf_counter() - t0
        if p.returncode != 0 or not out.exists():
            raise RuntimeError(f"OpenSees run failed (exit {p.returncode}): "
                               + " ".join((p.stderr or "").strip().splitlines()[-2:]))
        r = json.loads(out.read_text())
    r["process_s"] = process_s
    return r


# ---------------------------------------------------------------------------------------------
# converged reference and peak accuracy
# ---------------------------------------------------------------------------------------------

def _case_key(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def reference(refresh: bool = False, allow_compute: bool = True) -> dict | None:
    """Vertical tip history of our FEM at REFERENCE_ELEMENTS and REFERENCE_DT over the case's duration,
    sampled every 1 ms; cached in REFERENCE_FILE (recomputed when the case file changes or on refresh)."""
    from strainbeam_ros.config import load_case
    from strainbeam_ros.core import solvers

    path = CASES / "cantilever_1m.yaml"
    key = {"case": "cantilever_1m", "case_sha256_16": _case_key(path), "elements": REFERENCE_ELEMENTS,
           "dt_s": REFERENCE_DT}
    if REFERENCE_FILE.exists() and not refresh:
        ref = json.loads(REFERENCE_FILE.read_text())
        if all(ref.get(k) == v for k, v in key.items()):
            ref["cached"] = True
            return ref
    if not allow_compute:
        return None
    case = load_case(path, [f"structure.elements={REFERENCE_ELEMENTS}"])
    log(f"  computing the reference: cantilever_1m FEM, {REFERENCE_ELEMENTS} elements, dt = "
        f"{1e3 * REFERENCE_DT:g} ms, {case.transient.duration:g} s (once; cached in "
        f"{REFERENCE_FILE.relative_to(ROOT)}) ...")
    system, _, _ = solvers.build_system(case)
    t0 = time.perf_counter()
    res = solvers.simulate(case, system, duration=case.transient.duration, dt=REFERENCE_DT, record_nodes=False)
    wall = time.perf_counter() - t0
    if res.error:
        raise RuntimeError(f"reference run failed: {res.error}")
    t = np.asarray(res.t)
    dz = np.asarray(res.tip_displacement)[:, 2]
    stride = int(round(1e-3 / REFERENCE_DT))
    try:
        rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        rev = None
    ref = dict(key, duration_s=case.transient.duration, sample_dt_s=1e-3, computed_with_git=rev,
               wall_s=round(wall, 2), steps=int(res.steps),
               t=[round(float(x), 9) for x in t[::stride]], tip_dz=[float(x) for x in dz[::stride]])
    REFERENCE_FILE.parent.mkdir(parents=True, exist_ok=True)
    tmp = REFERENCE_FILE.with_suffix(".tmp")
    tmp.write_text(json.dumps(ref) + "\n")
    tmp.replace(REFERENCE_FILE)
    ref["cached"] = False
    return ref


def peak_accuracy(t, dz, ref: dict | None) -> dict:
    """Vertical tip peaks of a history and their errors against the reference over the same window."""
    t = np.asarray(t, float)
    dz = np.asarray(dz, float)
    out = {"tip_dz_max_m": float(dz.max()), "tip_dz_min_m": float(dz.min()), "window_s": float(t[-1])}
    if ref is None:
        return out
    rt, rz = np.asarray(ref["t"]), np.asarray(ref["tip_dz"])
    idx = np.rint(t / ref["sample_dt_s"]).astype(int)
    ok = (idx < len(rt)) & (np.abs(rt[np.minimum(idx, len(rt) - 1)] - t) < 1e-9)
    if not ok.all():
        return out  # samples not on the reference's 1 ms grid (other dt or duration)
    r = rz[idx]
    peak = np.abs(r).max()
    out.update({
        "ref_dz_max_m": float(r.max()), "ref_dz_min_m": float(r.min()),
        "peak_max_err": float((dz.max() - r.max()) / abs(r.max())),
        "peak_min_err": float((dz.min() - r.min()) / abs(r.min())),
        "peak_err": float(max(abs(dz.max() - r.max()) / abs(r.max()), abs(dz.min() - r.min()) / abs(r.min()))),
        "history_err": float(np.abs(dz - r).max() / peak),
    })
    return out


# ---------------------------------------------------------------------------------------------
# start-up: a whole CLI process, cold and warm
# ---------------------------------------------------------------------------------------------

def _cli() -> list[str]:
    exe = Path(sys.executable).parent / "strainbeam"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "strainbeam_ros.cli"]


def _run_process(cmd, env) -> float:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[-len(STARTUP_ARGS) - 1:])} exited {p.returncode}: "
                           + " ".join(p.stderr.strip().splitlines()[-2:]))
    return wall


def _import_profile(env) -> dict:
    cmd = [sys.executable, "-X", "importtime", "-m", "strainbeam_ros.cli", *STARTUP_ARGS]
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800)
    if p.returncode != 0:
        raise RuntimeError(f"-X importtime run exited {p.returncode}")
    total, top, own = 0, {}, {}
    for line in p.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        parts = line.split(":", 1)[1].split("|")
        if len(parts) != 3:
            continue
        try:
            self_us, cum_us = int(parts[0]), int(parts[1])
        except ValueError:
            continue
        name = parts[2][1:] if parts[2].startswith(" ") else parts[2]
        total += self_us
        pkg = name.strip().split(".")[0]
        own[pkg] = own.get(pkg, 0) + self_us  # every module of the package, wherever imported from
        if name.strip() and not name.startswith(" "):  # a top-level import (nested ones are indented)
            top[pkg] = top.get(pkg, 0) + cum_us

    def biggest(d):
        return {k: v / 1e6 for k, v in sorted(d.items(), key=lambda kv: -kv[1])[:6]}

    return {"import_s": total / 1e6, "top_level_s": biggest(top), "by_package_s": biggest(own)}


def startup(cold_runs: int, warm_runs: int) -> dict:
    """Wall time of `strainbeam simulate cantilever_1m --duration 0.01` as whole processes.
    cold_runs > 0: each cold run gets a fresh empty NUMBA_CACHE_DIR, the warm runs then reuse the last one.
    cold_runs == 0 (--quick): one run with the cache as found (NUMBA_CACHE_DIR as in the environment),
    then the warm runs."""
    # PYTHONPATH: the process runs this checkout's strainbeam_ros, as the in-process benchmarks do
    pp = os.pathsep.join([str(ROOT)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []))
    base = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=pp)
    cmd = _cli() + list(STARTUP_ARGS)
    out = {"command": "strainbeam " + " ".join(STARTUP_ARGS), "cold_s": [], "warm_s": []}
    with tempfile.TemporaryDirectory(prefix="sb-numba-cache-") as root:
        if cold_runs > 0:
            for i in range(cold_runs):
                d = Path(root) / f"cold{i}"
                d.mkdir()
                env = dict(base, NUMBA_CACHE_DIR=str(d))
                out["cold_s"].append(_run_process(cmd, env))
                log(f"  start-up cold #{i + 1}: {out['cold_s'][-1]:.2f} s")
            out["cache"] = "fresh NUMBA_CACHE_DIR per cold run; warm runs reuse the last one"
        else:
            env = base
            out["first_s"] = _run_process(cmd, env)
            log(f"  start-up first run (cache as found): {out['first_s']:.2f} s")
            out["cache"] = "NUMBA_CACHE_DIR " + (f"= {env['NUMBA_CACHE_DIR']}" if "NUMBA_CACHE_DIR" in env
                                                 else "unset (numba's default, __pycache__)")
        for i in range(warm_runs):
            out["warm_s"].append(_run_process(cmd, env))
            log(f"  start-up warm #{i + 1}: {out['warm_s'][-1]:.2f} s")
        out.update(_import_profile(env))
    out["cold_median_s"] = statistics.median(out["cold_s"]) if out["cold_s"] else None
    out["warm_median_s"] = statistics.median(out["warm_s"]) if out["warm_s"] else None
    return out


# ---------------------------------------------------------------------------------------------
# cost growth and the HALE wing
# ---------------------------------------------------------------------------------------------

def warm_up(case, system, dt) -> None:
    """An untimed two-step run of the system, so that the timed runs find the compiled kernels loaded
    (or compiled) and the lazy imports done."""
    from strainbeam_ros.core import solvers

    solvers.simulate(case, system, duration=2 * dt, dt=dt, record_nodes=False)


def _time_simulate(case, system, duration, dt, repeats):
    from strainbeam_ros.core import solvers

    walls, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = solvers.simulate(case, system, duration=duration, dt=dt, record_nodes=False)
        walls.append(time.perf_counter() - t0)
        if res.error:
            break
    return walls, res


def _iters(res) -> float:
    it = np.asarray(res.iterations[1:], float)
    return float(it.mean()) if it.size else float("nan")


def growth(repeats: int, duration: float, elements=GROWTH_ELEMENTS) -> dict:
    """ms per step of the cantilever FEM (dt = 1 ms, from rest) against the number of elements."""
    from strainbeam_ros.config import load_case
    from strainbeam_ros.core import solvers

    rows = []
    for n in elements:
        case = load_case(CASES / "cantilever_1m.yaml", [f"structure.elements={n}"])
        system, _, _ = solvers.build_system(case)
        dt = case.transient.dt
        warm_up(case, system, dt)
        walls, res = _time_simulate(case, system, duration, dt, repeats)
        wall = statistics.median(walls)
        steps = max(res.steps, 1)
        it = _iters(res)
        rows.append({"elements": n, "dof": int(system.nq), "dt_s": dt, "steps": int(res.steps),
                     "wall_s": wall, "wall_all_s": walls, "ms_per_step": 1e3 * wall / steps,
                     "iterations_mean": it, "ms_per_iteration": 1e3 * wall / steps / it if it > 0 else float("nan"),
                     "error": res.error})
        log(f"  growth {n:4d} elements: {rows[-1]['ms_per_step']:.2f} ms/step")
    fit = [r for r in rows if r["elements"] >= 20 and not r["error"]]
    out = {"case": "cantilever_1m", "solver": "FEM", "duration_s": duration, "repeats": repeats, "rows": rows}
    if len(fit) >= 2:
        x = np.log([r["elements"] for r in fit])
        out["exponent_ms_per_step"] = float(np.polyfit(x, np.log([r["ms_per_step"] for r in fit]), 1)[0])
        out["exponent_ms_per_iteration"] = float(np.polyfit(x, np.log([r["ms_per_iteration"] for r in fit]), 1)[0])
        out["fit_from"] = fit[0]["elements"]
    return out


def hale(repeats: int, duration: float, elements=HALE_ELEMENTS) -> dict:
    """hale_wing_aero, FEM with embedded aerodynamics at the case's dt (10 ms), from the static
    aeroelastic state.  ms per step of the marching = (wall(T) - wall(one step)) / (steps - 1), the
    median of the runs and the fastest of at least 3 one-step runs: the initial static aeroelastic
    solution (and the first step) drop out."""
    from strainbeam_ros.config import load_case
    from strainbeam_ros.core import solvers

    rows = []
    for n in elements:
        case = load_case(CASES / "hale_wing_aero.yaml", [f"structure.elements={n}"])
        system, _, _ = solvers.build_system(case)
        dt = case.transient.dt
        warm_up(case, system, dt)
        setup_walls, _ = _time_simulate(case, system, dt, dt, max(3, repeats))
        walls, res = _time_simulate(case, system, duration, dt, repeats)
        wall, setup = statistics.median(walls), min(setup_walls)  # fixed work: noise only adds to it
        ms = 1e3 * (wall - setup) / max(res.steps - 1, 1)
        d = np.asarray(res.tip_displacement)[:, 2]
        rows.append({"elements": n, "dof_elastic": int(system.nq), "dof_aero": int(system.n_inflow), "dt_s": dt,
                     "duration_s": res.steps * dt, "steps": int(res.steps), "wall_s": wall, "wall_all_s": walls,
                     "one_step_wall_s": setup, "ms_per_step": ms, "real_time_factor": 1e3 * dt / ms if ms > 0 else float("inf"),
                     "rtf_including_start": res.steps * dt / wall, "iterations_mean": _iters(res),
                     "tip_dz_min_m": float(d.min()), "tip_dz_max_m": float(d.max()), "error": res.error})
        log(f"  HALE {n} elements: {ms:.2f} ms/step over {res.steps} steps (one-step run {setup:.2f} s)")
    return {"case": "hale_wing_aero", "solver": "FEM, embedded aero", "duration_s": duration, "repeats": repeats,
            "rows": rows}


# ---------------------------------------------------------------------------------------------
# formatting
# ---------------------------------------------------------------------------------------------

def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:+.2f} %"


def fmt_peer(peer: dict) -> str:
    if peer.get("skipped"):
        return f"OpenSeesPy peer: skipped: {peer['skipped']}"
    ours, theirs = peer["ours"], peer["opensees"]
    lines = [
        f"OpenSeesPy peer, cantilever_1m, {peer['duration_s']:g} s simulated at dt = {1e3 * peer['dt_s']:g} ms: "
        f"{peer['repeats']} runs each, alternated ours/theirs, medians "
        f"(openseespy {theirs.get('version') or '?'}, Python 3.12, own venv)",
        f"{'code':<34}{'el.':>5}{'DOF':>6}{'steps':>7}{'wall [s]':>10}{'ms/step':>9}{'RTF':>8}{'it/step':>9}"
        f"{'tip dz max':>12}{'tip dz min':>12}{'peak err':>11}{'hist err':>10}",
    ]

    def row(name, r, acc):
        lines.append(f"{name:<34}{r['elements']:>5}{r['dof']:>6}{r['steps']:>7}{r['wall_s']:>10.3f}"
                     f"{r['ms_per_step']:>9.3f}{r['real_time_factor']:>8.3f}{r['iterations_mean']:>9.2f}"
                     f"{acc['tip_dz_max_m']:>12.5f}{acc['tip_dz_min_m']:>12.5f}"
                     f"{(_pct(acc['peak_err']) if 'peak_err' in acc else '-'):>11}"
                     f"{(_pct(acc['history_err']) if 'history_err' in acc else '-'):>10}")

    row("strainbeam FEM (generalized-alpha)", ours, ours["accuracy"])
    row("OpenSeesPy corotational (Newmark)", theirs, theirs["accuracy"])
    for extra in peer.get("opensees_refined", []):
        row(f"OpenSeesPy, {extra['elements']} el. (1 run)", extra, extra["accuracy"])
    ref = peer.get("reference")
    if ref:
        lines.append(f"reference: our FEM, {ref['elements']} elements, dt = {1e3 * ref['dt_s']:g} ms "
                     f"({'cached in ' + str(REFERENCE_FILE.relative_to(ROOT)) if ref.get('cached') else 'computed now'}, "
                     f"git {ref.get('computed_with_git')}); peaks over the same window: "
                     f"max {ours['accuracy'].get('ref_dz_max_m', float('nan')):.5f} m, "
                     f"min {ours['accuracy'].get('ref_dz_min_m', float('nan')):.5f} m")
    else:
        lines.append("reference: not available (no cached reference; --quick does not compute it)")
    lines.append("peak err = max of the relative errors of the max and the min vertical tip displacement vs the reference; "
                 "hist err = max_t |dz - dz_ref| / max |dz_ref|.")
    lines.append("wall: ours = solvers.simulate; OpenSeesPy = its own analysis loop (analyze(1, dt) per step, tip "
                 f"recorded), the whole process took {theirs['process_median_s']:.2f} s (median). "
                 "it/step: our residual evaluations per step; OpenSees's Newton iterations (testIter) per step.")
    ratio = peer["opensees_over_ours"]
    lines.append(f"OpenSeesPy wall / ours per simulated second: {ratio:.2f} (> 1: we are faster; "
                 f"issue 9 target >= {TARGETS['vs_opensees']:g}: {'reached' if ratio >= TARGETS['vs_opensees'] else 'not reached'})")
    lines.append(f"runs, ours: {', '.join(f'{w:.3f}' for w in ours['wall_all_s'])} s; OpenSeesPy: "
                 f"{', '.join(f'{w:.3f}' for w in theirs['wall_all_s'])} s")
    return "\n".join(lines)


def fmt_startup(s: dict) -> str:
    lines = [f"start-up: whole process `{s['command']}` ({s['cache']}):"]
    if s["cold_s"]:
        lines.append(f"  cold (first compile, empty numba cache): median {s['cold_median_s']:.2f} s  "
                     f"(runs {', '.join(f'{w:.2f}' for w in s['cold_s'])})")
    else:
        lines.append(f"  first run, cache as found: {s['first_s']:.2f} s  (cold start not measured under --quick)")
    if s["warm_s"]:
        lines.append(f"  warm (cache present):                  median {s['warm_median_s']:.2f} s  "
                     f"(runs {', '.join(f'{w:.2f}' for w in s['warm_s'])})")
    lines.append(f"  import time (-X importtime, sum of self times, warm): {s['import_s']:.2f} s; largest top-level "
                 "imports (cumulative): " + ", ".join(f"{k} {v:.2f} s" for k, v in s["top_level_s"].items()))
    if "by_package_s" in s:
        lines.append("  by package (self times of all its modules): "
                     + ", ".join(f"{k} {v:.2f} s" for k, v in s["by_package_s"].items()))
    return "\n".join(lines)


def fmt_growth(g: dict) -> str:
    lines = [f"cost growth: cantilever_1m FEM, dt = 1 ms, {g['duration_s']:g} s from rest, median of {g['repeats']}",
             f"{'elements':>9}{'DOF':>6}{'steps':>7}{'ms/step':>10}{'it/step':>9}{'ms/it':>9}{'vs 20 el.':>11}"]
    base = next((r["ms_per_step"] for r in g["rows"] if r["elements"] == 20), None)
    for r in g["rows"]:
        rel = f"{r['ms_per_step'] / base:.2f}x" if base else "-"
        lines.append(f"{r['elements']:>9}{r['dof']:>6}{r['steps']:>7}{r['ms_per_step']:>10.3f}{r['iterations_mean']:>9.2f}"
                     f"{r['ms_per_iteration']:>9.3f}{rel:>11}" + (f"  ERROR: {r['error']}" if r["error"] else ""))
    if "exponent_ms_per_step" in g:
        e = g["exponent_ms_per_step"]
        lines.append(f"fitted exponent (least squares of log ms/step vs log elements, {g['fit_from']} el. and up): "
                     f"{e:.2f}  (per sub-iteration: {g['exponent_ms_per_iteration']:.2f}; issue 9 target <= "
                     f"{TARGETS['growth_exponent']:g}: {'reached' if e <= TARGETS['growth_exponent'] else 'not reached'})")
    return "\n".join(lines)


def fmt_hale(h: dict, full_duration: float) -> str:
    lines = [f"HALE wing: hale_wing_aero FEM, embedded aero, from the static aeroelastic state, {h['duration_s']:g} s "
             f"simulated (the case's full run is {full_duration:g} s: --hale-duration {full_duration:g}), median of {h['repeats']}",
             f"{'elements':>9}{'DOF (el+aero)':>15}{'dt [ms]':>9}{'steps':>7}{'wall [s]':>10}{'ms/step':>9}{'RTF':>8}"
             f"{'RTF incl. start':>17}{'it/step':>9}{'tip dz range [m]':>20}"]
    for r in h["rows"]:
        dof = f"{r['dof_elastic'] + r['dof_aero']} ({r['dof_elastic']}+{r['dof_aero']})"
        rng = f"{r['tip_dz_min_m']:.3f}..{r['tip_dz_max_m']:.3f}"
        lines.append(f"{r['elements']:>9}{dof:>15}{1e3 * r['dt_s']:>9.3g}{r['steps']:>7}{r['wall_s']:>10.2f}"
                     f"{r['ms_per_step']:>9.3f}{r['real_time_factor']:>8.2f}{r['rtf_including_start']:>17.2f}"
                     f"{r['iterations_mean']:>9.2f}{rng:>20}" + (f"  ERROR: {r['error']}" if r["error"] else ""))
    lines.append("ms/step = (median wall of the run - fastest of >= 3 one-step runs) / (steps - 1): the marching alone, "
                 "without the initial static aeroelastic solution; RTF = dt / (ms/step); 'RTF incl. start' = simulated s / "
                 "whole wall. Short runs (--quick) make this difference noisy.")
    r20 = next((r for r in h["rows"] if r["elements"] == 20), None)
    if r20:
        lines.append(f"issue 9 target: 20 el. >= {TARGETS['hale_rtf']:g}x real time over 100 s: "
                     f"{'reached' if r20['rtf_including_start'] >= TARGETS['hale_rtf'] else 'not reached'} at this duration "
                     f"(RTF incl. start {r20['rtf_including_start']:.2f})")
    return "\n".join(lines)


def peer_summary(our_row: dict, our_t, our_dz, runs: list[dict], ref: dict | None, refined: list[dict] = ()) -> dict:
    """The peer comparison from the alternated runs: our cantilever FEM row (its repeats) and the OpenSees runs."""
    def summarize(r_list, elements):
        walls = [r["wall_s"] for r in r_list]
        last = r_list[-1]
        wall = statistics.median(walls)
        steps = last["steps"]
        it = np.asarray(last["iterations"], float)
        simulated = steps * last["dt_s"]
        return {"code": "OpenSeesPy", "version": last.get("version"), "elements": elements, "dof": last["dof"],
                "dt_s": last["dt_s"], "steps": steps, "wall_s": wall, "wall_all_s": walls,
                "process_median_s": statistics.median(r["process_s"] for r in r_list),
                "ms_per_step": 1e3 * wall / max(steps, 1), "real_time_factor": simulated / wall if wall else float("inf"),
                "iterations_mean": float(it.mean()) if it.size else float("nan"),
                "iterations_max": int(it.max()) if it.size else 0,
                "accuracy": peak_accuracy(last["t"], last["tip_dz"], ref), "error": last.get("error")}

    theirs = summarize(runs, runs[-1]["elements"])
    ours = {"code": "strainbeam", "elements": our_row["elements"], "dof": our_row["dof"], "dt_s": our_row["dt_s"],
            "steps": our_row["steps"], "wall_s": our_row["wall_s"], "wall_all_s": our_row["wall_all_s"],
            "ms_per_step": our_row["ms_per_step"], "real_time_factor": our_row["real_time_factor"],
            "iterations_mean": our_row["iterations_mean"], "accuracy": peak_accuracy(our_t, our_dz, ref)}
    per_s_ours = ours["wall_s"] / (ours["steps"] * ours["dt_s"])
    per_s_theirs = theirs["wall_s"] / (theirs["steps"] * theirs["dt_s"])
    out = {"case": "cantilever_1m", "duration_s": ours["steps"] * ours["dt_s"], "dt_s": ours["dt_s"],
           "repeats": len(runs), "ours": ours, "opensees": theirs, "opensees_over_ours": per_s_theirs / per_s_ours,
           "opensees_refined": [summarize([r], r["elements"]) for r in refined]}
    if ref is not None:
        out["reference"] = {k: ref.get(k) for k in ("elements", "dt_s", "cached", "computed_with_git", "wall_s")}
    return out
