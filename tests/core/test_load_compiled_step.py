"""generalized_alpha.load_compiled_step loads the step's machine code without stepping: the run that follows
is bit for bit the run without it, and neither the state, its tangent cache nor the aero side changes."""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers
from strainbeam_ros.core.aero import partitioned
from strainbeam_ros.core.integrators import generalized_alpha as ga


def _steps(system, s, dt, p, n):
    out = []
    for _ in range(n):
        s, info = ga.step(system, s, dt, p, None)
        out.append((s.q.copy(), s.qd.copy(), s.u.copy(), info.iterations))
    return out


@pytest.mark.parametrize("name, scheme", [("cantilever_1m", None), ("hale_wing_aero", None),
                                          ("hale_wing_aero", "predicted")])
def test_the_run_after_loading_is_the_run_without(name, scheme):
    case = load_case(resolve_case_path(name))
    p = ga.AlphaParams.of(case.transient)
    dt = case.transient.dt
    runs = []
    for load in (False, True):
        system, _, _ = solvers.build_system(case)
        if scheme:
            system, server = partitioned.in_process(system, p, scheme)
        s = solvers.initial(system, case)
        q0 = s.q.copy()
        if load:
            before = (server.committed, server.trial, server._lin) if scheme else None
            assert ga.load_compiled_step(system, s, dt, p)
            assert s.tangent is None and np.array_equal(s.q, q0)
            if scheme:  # the aero side was not asked anything
                assert (server.committed, server.trial, server._lin) == before
        runs.append(_steps(system, s, dt, p, 3))
    for a, b in zip(*runs):
        for x, y in zip(a[:3], b[:3]):
            np.testing.assert_array_equal(x, y)
        assert a[3] == b[3]


def test_a_system_that_does_not_step_in_compiled_code_is_left_alone():
    # the exact coupling (an exchange per sub-iterate) steps in Python: nothing to load
    case = load_case(resolve_case_path("hale_wing_aero"))
    p = ga.AlphaParams.of(case.transient)
    system, _ = partitioned.in_process(solvers.build_system(case)[0], p, "exact")
    assert not ga.load_compiled_step(system, solvers.initial(system, case), case.transient.dt, p)
