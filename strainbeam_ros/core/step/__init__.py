"""One time step of the strain-based beam, compiled (numba, ``cache=True``), as its stages in order.

    s0_layout      the case laid out once in flat arrays: elements as a tree, nodes, stations, half-element
                   segments (mass and load integration)
    s1_kinematics  strains -> frames, Jacobian twists, velocities, J_dot eps_dot        (Eq. 4-6, 9)
    s2_loads       inertial (constant mass on h), gravity, elastic, point / distributed /
                   commanded loads as wrenches, J^T of them                             (Eq. 8, 12)
    s3_aero        strip motion, thin-airfoil loads, flaps, gusts, Peters inflow         (Eq. 13-16, 14)
    s4_residual    r(x) = M x + f projected on the FEM or modal coordinates, the
                   iteration matrix                                                     (Eq. 10, 17, 21-23)
    s5_newton      generalized-alpha predictor, Newton sub-iterations, update           (Chung-Hulbert)

Data flows forward in flat arrays (Layout -> Work -> Strips); each stage's functions say
"Update <outputs> given <inputs>".  Python enters once per step (integrators.generalized_alpha.step)
or once per evaluation (system.BeamSystem.evaluate, for statics, modes and the partitioned coupling),
and both run the same stages: there is one implementation of the physics.  `warmup` compiles (or loads
from the cache) every kernel a run can need.
"""

import hashlib as _hashlib
import os as _os
from pathlib import Path as _Path

# numba's cache checks each function's own source file only: a kernel that inlines or calls one from
# another file would keep stale machine code after that file changes.  The sources of every module
# with compiled functions are hashed together; when the hash moves, their cached code is dropped.
_HERE = _Path(__file__).resolve().parent
_SOURCES = sorted(_HERE.glob("s*.py")) + [_HERE / "se3.py", _HERE.parent / "rigid_body.py",
                                          _HERE.parent / "aero" / "airfoil.py"]


def _cache_dirs():
    dirs = [_HERE / "__pycache__", _HERE.parent / "__pycache__", _HERE.parent / "aero" / "__pycache__"]
    if _os.environ.get("NUMBA_CACHE_DIR"):
        dirs.append(_Path(_os.environ["NUMBA_CACHE_DIR"]))
    return dirs


def _refresh_cache() -> None:
    h = _hashlib.sha256()
    for f in _SOURCES:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    want = h.hexdigest()
    stamp = _HERE / "__pycache__" / "kernels.sha256"
    try:
        if stamp.read_text() == want:
            return
    except OSError:
        pass
    try:
        for d in _cache_dirs():
            if d.is_dir():
                for f in list(d.rglob("*.nbi")) + list(d.rglob("*.nbc")):
                    f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(want)
    except OSError:
        pass  # a read-only install compiles in memory; nothing to refresh


_refresh_cache()


def cache_is_warm() -> bool:
    """Whether numba's cache holds the step's entry (s6_run.run) for these sources: a process then loads
    the kernels in seconds instead of compiling them for minutes.  numba looks only in NUMBA_CACHE_DIR
    when it is set, else next to the sources."""
    d = _Path(_os.environ["NUMBA_CACHE_DIR"]) if _os.environ.get("NUMBA_CACHE_DIR") else _HERE / "__pycache__"
    return d.is_dir() and any(d.rglob("s6_run.run-*.nbi"))
