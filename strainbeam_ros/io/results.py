"""Write a transient solution to a directory: summary.json, timeseries.csv, result.npz.

Each file is written to a temporary name in the same directory and then renamed
over the final name (`os.replace`), so a reader never sees a half-written file and
an interrupted write leaves the previous file intact.  Numpy only, no ROS.
"""
from __future__ import annotations

import io
import json
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # annotations only: a recorder, replay or viewer that imports io must not load the solvers
    from ..core.model import Case
    from ..core.solvers import TransientResult

SUMMARY = "summary.json"
TIMESERIES = "timeseries.csv"
ARRAYS = "result.npz"

ARRAY_FIELDS = ("t", "tip_position", "tip_displacement", "tip_velocity", "nodes", "eps", "body_velocity",
                "body_position", "momentum", "energy", "iterations")
# the invariants of a run (core.solvers.TransientResult; docs/numerics.md, "Outputs"): momenta in G about
# G's origin, energies and works in J, their balance E_kin + E_strain + V_grav - W_ext + W_damp
INVARIANT_FIELDS = ("momentum", "angular_momentum", "kinetic_energy", "strain_energy", "gravity_potential",
                    "external_work", "damping_work", "energy_balance")


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o644)  # mkstemp creates 0600; results are ordinary shared files
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _stack(values: list, width: tuple[int, ...] = ()) -> np.ndarray:
    if not values:
        return np.zeros((0,) + width)
    return np.asarray(np.stack([np.asarray(v, float) for v in values]))


def result_arrays(result: TransientResult) -> dict[str, np.ndarray]:
    """All recorded histories of a TransientResult as numpy arrays (first axis = output sample)."""
    return {
        "t": np.asarray(result.t, float).reshape(-1),
        "tip_position": _stack(result.tip_position, (3,)),
        "tip_displacement": _stack(result.tip_displacement, (3,)),
        "tip_velocity": _stack(result.tip_velocity, (3,)),
        "nodes": _stack(result.nodes, (0, 3)),
        "eps": _stack(result.eps, (0,)),
        "body_velocity": _stack(result.body_velocity, (3,)),
        "body_position": _stack(result.body_position, (3,)),
        "momentum": _stack(result.momentum, (3,)),
        "energy": np.asarray(result.energy, float).reshape(-1),
        "iterations": np.asarray(result.iterations, int).reshape(-1),
        "angular_momentum": _stack(result.angular_momentum, (3,)),
        **{k: np.asarray(getattr(result, k), float).reshape(-1) for k in INVARIANT_FIELDS[2:]},
    }


def invariants(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The invariant histories out of `result_arrays` (for `simulate --json`)."""
    return {k: arrays[k] for k in INVARIANT_FIELDS}


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def summary(result: TransientResult, case: Case, meta: dict | None = None) -> dict[str, Any]:
    meta = dict(meta or {})
    arr = result_arrays(result)
    disp = arr["tip_displacement"]
    if len(disp):
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN histories of a diverged run
            max_abs = np.nanmax(np.abs(disp), axis=0)
            max_norm = float(np.nanmax(np.linalg.norm(disp, axis=1)))
    else:
        max_abs, max_norm = np.full(3, np.nan), float("nan")
    out = {
        "case": case.name,
        "steps": int(result.steps),
        "outputs": int(len(arr["t"])),
        "t_end": _finite_or_none(float(arr["t"][-1])) if len(arr["t"]) else None,
        "wall_time_s": float(result.wall_time_s),
        "dt": float(meta.pop("dt", case.transient.dt)),
        "duration": float(meta.pop("duration", case.transient.duration)),
        "max_tip_displacement": {
            "abs_per_axis": [_finite_or_none(v) for v in max_abs],
            "norm": _finite_or_none(max_norm),
        },
        "error": result.error,
    }
    out.update({k: v for k, v in meta.items() if k not in out})
    out.setdefault("status", "error" if result.error else "complete")
    return out


def timeseries_csv(result: TransientResult, free: bool) -> str:
    arr = result_arrays(result)
    cols = ["t", "tip_dx", "tip_dy", "tip_dz", "tip_vx", "tip_vy", "tip_vz"]
    parts = [arr["t"][:, None], arr["tip_displacement"], arr["tip_velocity"]]
    n = len(arr["t"])
    if free:
        cols += ["body_vx", "body_vy", "body_vz"]
        bv = arr["body_velocity"]
        parts.append(bv if len(bv) == n else np.full((n, 3), np.nan))
    # the invariants last, so the columns above keep their places
    for k in INVARIANT_FIELDS:
        three = k.endswith("momentum")
        cols += [f"{k}_{a}" for a in "xyz"] if three else [k]
        v = arr[k]
        parts.append(v if len(v) == n else np.full((n, 3 if three else 1), np.nan))
    buf = io.StringIO()
    buf.write(",".join(cols) + "\n")
    if n:
        np.savetxt(buf, np.hstack([p.reshape(n, -1) for p in parts]), delimiter=",", fmt="%.10g")
    return buf.getvalue()


def write_results(out_dir: str | os.PathLike, result: TransientResult, case: Case, meta: dict | None = None) -> Path:
    """Write summary.json, timeseries.csv and result.npz into out_dir (created if needed).

    `meta` is merged into the summary (e.g. solver, modes, dof, dt and duration as run).
    Raises OSError if the directory or a file cannot be written.  Returns out_dir.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    free = case.structure.boundary == "free"

    buf = io.BytesIO()
    np.savez_compressed(buf, **result_arrays(result))  # small: it must fit where the bag hit a size cap
    _atomic_write(out / ARRAYS, buf.getvalue())
    _atomic_write(out / TIMESERIES, timeseries_csv(result, free).encode())
    write_summary_dict(out, summary(result, case, meta))  # last: a summary means the other files are its run's
    return out


def write_summary_dict(out_dir: str | os.PathLike, data: dict) -> None:
    """summary.json from a dict (atomically); e.g. the `status: running` one a recorded run starts with."""
    text = json.dumps(jsonable(data), indent=2, allow_nan=False)
    _atomic_write(Path(out_dir) / SUMMARY, (text + "\n").encode())


def jsonable(o):
    """Plain JSON types: numpy scalars/arrays to Python, non-finite floats to None, paths to str."""
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, np.generic):
        return jsonable(o.item())
    if isinstance(o, float):
        return _finite_or_none(o)
    if isinstance(o, (str, int, bool)) or o is None:
        return o
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    return str(o)


def load_results(out_dir: str | os.PathLike) -> dict[str, Any]:
    """Read back a results directory: {'summary': dict, 'arrays': {name: ndarray}}."""
    out = Path(out_dir)
    summary_ = json.loads((out / SUMMARY).read_text())
    with np.load(out / ARRAYS) as z:
        arrays = {k: z[k] for k in z.files}
    return {"summary": summary_, "arrays": arrays}
