"""The partitioned coupling (aero side owning the inflow, as the aero node does) against the
monolithic (embedded) step: same static state, same transient, same work per step."""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers
from strainbeam_ros.core.aero import partitioned as pt
from strainbeam_ros.core.integrators import generalized_alpha as ga


@pytest.fixture(scope="module")
def pair():
    case = load_case(resolve_case_path("hale_wing_aero"))
    emb, _, _ = solvers.build_system(case)
    tr = case.transient
    server = pt.InflowServer(emb.aero, ga.AlphaParams.of(tr))
    calls = []

    def provider(req):
        calls.append(req.kind)
        return server(req)

    return case, emb, pt.partition(emb, provider), server, calls


def test_static_aeroelastic_state_is_the_embedded_one(pair):
    case, emb, part, _, calls = pair
    tip = emb.asm.tip_node(case.tip_member)
    a = solvers.static(emb, case.static).kin.p[tip]
    b = solvers.static(part, case.static).kin.p[tip]
    assert a[2] > 4.0  # the 25 m/s wing bends 4.4 m up
    assert np.linalg.norm(a - b) < 1e-8 * np.linalg.norm(a)
    assert set(calls) == {pt.STATIC}


def test_transient_follows_the_embedded_one_with_the_same_work(pair):
    case, emb, part, server, calls = pair
    calls.clear()
    re = solvers.simulate(case, emb, duration=3.0, record_nodes=False)
    rp = solvers.simulate(case, part, duration=3.0, record_nodes=False)
    assert re.error is None and rp.error is None
    ze, zp = np.array(re.tip_displacement), np.array(rp.tip_displacement)
    swing = np.ptp(ze[:, 2])
    assert swing > 1e-4  # the seeded motion is there to compare
    # both satisfy the same discrete equations; they differ by the sub-iteration tolerance only
    assert np.max(np.abs(ze - zp)) < 1e-3 * swing
    # one exchange per sub-iterate: the condensed aero tangent keeps the monolithic iteration count
    steps = rp.steps
    n_step_calls = sum(1 for k in calls if k == pt.STEP)
    assert n_step_calls == sum(rp.iterations[1:])
    assert np.mean(rp.iterations[1:]) < np.mean(re.iterations[1:]) + 0.5
    # every accepted step was committed: the aero side holds exactly the solver's last state
    assert server.committed.step == steps and server.trial is None
    assert server.committed.t == pytest.approx(rp.t[-1])


def test_a_request_out_of_order_is_an_error_not_a_silent_restart(pair):
    case, emb, part, server, _ = pair
    state = solvers.initial(part, case)
    state, _ = ga.step(part, state, case.transient.dt, ga.AlphaParams(), pt.step_inputs(None, 1, 0.01))
    with pytest.raises(pt.CouplingError, match="no inflow state at step 4"):
        ga.step(part, state, 0.01, ga.AlphaParams(), pt.step_inputs(None, 5, 0.01))
    with pytest.raises(pt.CouplingError, match="commit of step 7"):
        pt.commit(part, 7, 0.07)
