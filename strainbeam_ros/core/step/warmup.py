"""Compile (or load from numba's cache) every kernel of the step before a run needs it.

The machine code is cached next to the sources (``__pycache__``, numba ``cache=True``) and reused by every
later process until a source changes; the first compile takes a minute on one core.  A node or a test
suite calls `warmup()` once at start so no step waits on the compiler:

    python -m strainbeam_ros.core.step.warmup
"""
from __future__ import annotations

import time


def warmup() -> float:
    """Run a few steps of each kind of system (FEM, modal, free-flying, embedded aero with a flap, gust and
    turbulence, static, the partitioned coupling's two sides), in blocks and one step at a time, on small
    synthetic cases; returns the seconds it took."""
    import numpy as np

    from ..model import (Aero, BodyInitial, Case, ControlSurface, Gust, Member, PointLoad, Section,
                         Structure, TimeFunction, Turbulence, DistributedLoad)
    from .. import solvers

    t0 = time.perf_counter()
    sec = Section(stiffness=np.diag([1e6, 50.0, 100.0, 1e3]), mass=0.5, inertia=(1e-3, 1e-4, 1e-3))
    mem = Member("m", 1.0, 4, sec)
    pl = (PointLoad("tip", 0, 1.0, force=(0.0, 0.0, 1.0), time=TimeFunction("sine", 20.0)),)
    dl = (DistributedLoad("d", 0, 0.0, 1.0, force=(0.0, 0.0, 0.1)),)
    clamped = Case("warm", Structure((mem,)), point_loads=pl, distributed_loads=dl)
    free = Case("warm-free", Structure((mem,), boundary="free", gravity=(0.0, 0.0, -9.8)), point_loads=pl,
                body=BodyInitial(angular_velocity=(0.1, 0.0, 0.0)))
    aero = Aero(speed=10.0, density=1.0, chord=0.2, control_surfaces=(ControlSurface("f", 0, 0.5, 1.0, 0.75),),
                gust=Gust(amplitude=0.1), turbulence=Turbulence(sigma=0.1))
    wing = Case("warm-aero", Structure((mem,)), aero=aero)
    from ..aero import partitioned
    from ..integrators import generalized_alpha as ga

    def each_step(state, info):  # a watcher makes simulate enter the step once per step (as the nodes do)
        return None

    for case, modes in ((clamped, None), (clamped, 2), (free, None), (wing, None)):
        system, _, _ = solvers.build_system(case, modes=modes)
        solvers.simulate(case, system, duration=2e-3, dt=1e-3, record_nodes=False)
        solvers.simulate(case, system, duration=2e-3, dt=1e-3, record_nodes=False, on_step=each_step)
    system = solvers.build_system(wing)[0]
    solvers.static(system, wing.static)
    # the aero node's side (inflow server, linearization) and the solver's partitioned step, both schemes
    for scheme in ("predicted", "exact"):
        psys, _ = partitioned.in_process(system, ga.AlphaParams.of(wing.transient), scheme)
        solvers.simulate(wing, psys, duration=3e-3, dt=1e-3, record_nodes=False)
    return time.perf_counter() - t0


def main(args=None) -> int:
    print(f"compiled step kernels ready in {warmup():.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
