"""The partitioned coupling (aero side owning the inflow, as the aero node does) against the
monolithic (embedded) step: same static state, same transient, same work per step."""
from dataclasses import replace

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

    return case, emb, pt.partition(emb, provider, "exact"), server, calls


def test_static_aeroelastic_state_is_the_embedded_one(pair):
    case, emb, part, _, calls = pair
    tip = emb.asm.tip_node(case.tip_member)
    a = solvers.static(emb, case.static).kin.p[tip]
    b = solvers.static(part, case.static).kin.p[tip]
    assert a[2] == pytest.approx(4.4125, rel=0.005)  # the 25 m/s wing bends 4.41 m up (README)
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
    # one exchange per sub-iterate; the condensed aero tangent (no aerodynamic stiffness: the exact
    # scheme has no load derivatives) costs at most one sub-iteration more than the monolithic step
    steps = rp.steps
    n_step_calls = sum(1 for k in calls if k == pt.STEP)
    assert n_step_calls == sum(rp.iterations[1:])
    assert np.mean(rp.iterations[1:]) < np.mean(re.iterations[1:]) + 1.0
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


@pytest.mark.parametrize("scheme", ["linearized", "predicted"])
def test_linearized_schemes_follow_the_embedded_one_with_one_answer_per_step(pair, scheme):
    """Sub-iterations on the loads linearized about the step's first motion (the inflow's exact response
    included); the COMMIT carries the accepted motion, where the aero side advances lambda exactly."""
    case, emb, _, _, _ = pair
    server = pt.InflowServer(emb.aero, ga.AlphaParams.of(case.transient))
    calls, errors = [], []

    def provider(req):
        calls.append((req.kind, req.motion is not None))
        out = server(req)
        if req.kind == pt.COMMIT and req.motion is not None:
            errors.append(server.linearization_error)
        return out

    part = pt.partition(emb, provider, scheme)
    re = solvers.simulate(case, emb, duration=3.0, record_nodes=False)
    rp = solvers.simulate(case, part, duration=3.0, record_nodes=False)
    assert re.error is None and rp.error is None
    ze, zp = np.array(re.tip_displacement), np.array(rp.tip_displacement)
    assert np.max(np.abs(ze - zp)) < 1e-3 * np.ptp(ze[:, 2])
    # the iteration matrix from the load derivatives: the monolithic step's work
    assert np.mean(rp.iterations[1:]) < np.mean(re.iterations[1:]) + 0.5
    steps = rp.steps
    linearize = sum(1 for k, _ in calls if k == pt.LINEARIZE)
    assert not any(k == pt.STEP for k, _ in calls)  # no sub-iterate goes to the aero side
    assert sum(1 for k, m in calls if k == pt.COMMIT and m) == steps  # every commit carries its motion
    c = pt.coupling_of(part)
    if scheme == "linearized":
        assert linearize == steps
    else:  # the commit's answer linearizes the next step, from the third step on
        assert linearize <= 3 and c.predicted >= steps - 3
    # the linearized loads at the accepted motion are the exact ones to far below the sub-iteration tolerance
    e = np.array([x for x in errors if not np.isnan(x)])
    assert len(e) >= steps - 1 and e.max() < 1e-6
    assert 0 < c.linearization_error_max <= e.max()  # what the aero side reported back
    assert server.committed.step == steps and server.committed.t == pytest.approx(rp.t[-1])


def test_the_jacobian_is_the_derivative_of_the_loads(pair):
    """The LINEARIZE answer's jacobian against central differences of the aero side's exact trial."""
    case, emb, _, _, _ = pair
    params = ga.AlphaParams.of(case.transient)
    server = pt.InflowServer(emb.aero, params)
    part = pt.partition(emb, server, "exact")
    state = solvers.initial(part, case)
    state, _ = ga.step(part, state, 0.01, params, pt.step_inputs(None, 1, 0.01))
    pt.commit(part, 1, state.t)
    ev = part.evaluate(state.q, state.qd, state.u, state.pose, state.t)
    motion = emb.aero.strip_motion(ev.kin, ev.beta, ev.h_acc0)
    req = pt.LoadRequest(pt.LINEARIZE, 2, state.t + 0.01, 0.01, motion, ev.C_BG)
    ans = server(req)
    p0 = pt.pack_motion(motion)
    rng = np.random.default_rng(1)
    d = rng.standard_normal(p0.shape) * np.maximum(np.abs(p0), 1.0) * 1e-5
    d[:, :9] *= 0.1

    def loads(p):
        st, aev = pt.inflow_trial(emb.aero, server.committed, replace(req, motion=pt.unpack_motion(p)), params)
        return np.concatenate([aev.strip_forces, aev.strip_moments], axis=1)

    central = (loads(p0 + d) - loads(p0 - d)) / 2.0
    lin = np.einsum("kij,kj->ki", ans.jacobian, d)
    assert np.max(np.abs(lin - central)) < 1e-5 * np.max(np.abs(central))
    assert np.allclose(np.concatenate([ans.force, ans.moment], axis=1), loads(p0), rtol=0, atol=1e-12)


@pytest.mark.parametrize("overrides", [["aero.gust.amplitude=3", "aero.gust.length=10", "aero.gust.start=0.05"],
                                       ["aero.turbulence.sigma=1.0"]], ids=["gust", "turbulence"])
def test_the_jacobian_holds_in_a_gust_and_in_turbulence(overrides):
    """Through a gust (or a frozen turbulence field) the loads depend on the strips' positions too: the
    LINEARIZE answer's jacobian, built through the strips' relative motion, against central differences of
    the exact trial, five steps into the gust, column group by column group."""
    case = load_case(resolve_case_path("hale_wing_aero"), overrides)
    emb, _, _ = solvers.build_system(case)
    params = ga.AlphaParams.of(case.transient)
    server = pt.InflowServer(emb.aero, params)
    part = pt.partition(emb, server, "exact")
    state = solvers.initial(part, case)
    for k in range(1, 6):
        state, _ = ga.step(part, state, 0.01, params, pt.step_inputs(None, k, 0.01))
        pt.commit(part, k, state.t)
    ev = part.evaluate(state.q, state.qd, state.u, state.pose, state.t)
    motion = emb.aero.strip_motion(ev.kin, ev.beta, ev.h_acc0)
    req = pt.LoadRequest(pt.LINEARIZE, 6, state.t + 0.01, 0.01, motion, ev.C_BG)
    ans = server(req)
    p0 = pt.pack_motion(motion)
    d = np.random.default_rng(2).standard_normal(p0.shape) * np.maximum(np.abs(p0), 1.0) * 1e-5
    d[:, :9] *= 0.1

    def loads(p):
        st, aev = pt.inflow_trial(emb.aero, server.committed, replace(req, motion=pt.unpack_motion(p)), params)
        return np.concatenate([aev.strip_forces, aev.strip_moments], axis=1)

    for cols in (slice(0, 9), slice(9, 12), slice(12, 15), slice(15, 18), slice(18, 21), slice(21, 24)):
        dd = np.zeros_like(d)
        dd[:, cols] = d[:, cols]
        central = (loads(p0 + dd) - loads(p0 - dd)) / 2.0
        assert np.max(np.abs(central)) > 0.0, cols  # every group moves the loads here, the position too
        lin = np.einsum("kij,kj->ki", ans.jacobian, dd)
        assert np.max(np.abs(lin - central)) < 1e-4 * np.max(np.abs(central)), cols


def test_a_large_reported_linearization_error_tightens_the_guard():
    """The solver side halves its drift tolerance when the aero side reports a linearization error
    above error_tolerance, and asks for a linearization where the motion left the tighter guard."""
    n = 2
    J = np.zeros((n, pt.LOAD_WIDTH, pt.MOTION_WIDTH))
    J[:, 2, 12] = 1.0  # lift per unit velocity x
    asked = []

    def provider(req):
        asked.append(req.kind)
        if req.kind == pt.COMMIT:
            return None
        return pt.StripLoads(np.ones((n, 3)), np.ones((n, 3)), J, pt.pack_motion(req.motion), req.step, req.t,
                             1e-3 if len(asked) > 1 else float("nan"))

    class M:  # a strip motion with every component zero but the velocity
        def __init__(self, vx):
            self.R = np.zeros((n, 3, 3))
            self.p, self.acc, self.omega, self.omega_dot = (np.zeros((n, 3)) for _ in range(4))
            self.v = np.zeros((n, 3))
            self.v[:, 0] = vx

    c = pt.LinearizedLoads(provider, predict=False, drift_tolerance=3e-3, error_tolerance=1e-5)
    step = lambda k, vx: c(pt.LoadRequest(pt.STEP, k, 0.01 * k, 0.01, M(vx), np.eye(3)))  # noqa: E731
    step(1, 0.0)
    assert asked == [pt.LINEARIZE]
    step(1, 2e-3)  # within 3e-3 of the loads: linearized
    assert asked == [pt.LINEARIZE] and c.drift_tolerance == 3e-3
    c(pt.LoadRequest(pt.COMMIT, 1, 0.01, 0.0, None, np.eye(3)))
    step(2, 0.0)  # its answer reports 1e-3 > 1e-5: the guard halves
    assert c.tightened == 1 and c.drift_tolerance == pytest.approx(1.5e-3)
    step(2, 2e-3)  # now outside the guard: a new linearization
    assert asked.count(pt.LINEARIZE) == 3


def test_a_tightened_guard_relaxes_back_after_a_calm_spell():
    """After the guard halved, RELAX_AFTER reports in a row below RELAX_ERROR x error_tolerance double the
    drift tolerance back, never past where it started; a report in between that is not small restarts
    the count, and a large one halves it again."""
    reported = []

    def provider(req):
        if req.kind == pt.COMMIT:
            return None
        n = 1
        return pt.StripLoads(np.ones((n, 3)), np.ones((n, 3)), np.zeros((n, 6, 24)), np.zeros((n, 24)), req.step,
                             req.t, reported.pop(0) if reported else float("nan"))

    c = pt.LinearizedLoads(provider, predict=False, drift_tolerance=4e-3, error_tolerance=1e-5)
    ask = lambda k: c.linearize(pt.LoadRequest(pt.STEP, k, 0.01 * k, 0.01, None, np.eye(3)))  # noqa: E731
    reported += [1e-4, 1e-4]  # two large errors: 4e-3 -> 1e-3
    ask(1), ask(2)
    assert c.tightened == 2 and c.drift_tolerance == pytest.approx(1e-3)
    small = 0.5 * pt.RELAX_ERROR * 1e-5
    reported += [small] * (pt.RELAX_AFTER - 1) + [0.5e-5]  # not small enough at the end: no relaxing
    for k in range(pt.RELAX_AFTER):
        ask(3 + k)
    assert c.relaxed == 0 and c.drift_tolerance == pytest.approx(1e-3)
    reported += [small] * (3 * pt.RELAX_AFTER)
    for k in range(3 * pt.RELAX_AFTER):
        ask(1000 + k)
    assert c.relaxed == 2 and c.drift_tolerance == pytest.approx(4e-3)  # 1e-3 -> 2e-3 -> 4e-3, and no further
    reported.append(2e-5)
    ask(5000)
    assert c.tightened == 3 and c.drift_tolerance == pytest.approx(2e-3)


def test_the_iteration_matrix_carries_the_derivative_of_the_linearized_loads():
    """In the linearized schemes the aero part of the iteration matrix is J (the loads' derivatives
    with respect to the strip motion) chained with the motion's dependence on the accelerations: it
    matches central differences of the step's aero residual (the structure's removed) closely."""
    case = load_case(resolve_case_path("hale_wing_aero"), ["transient.perturbation=1.0"])
    emb, _, _ = solvers.build_system(case)
    params = ga.AlphaParams.of(case.transient)
    part, _ = pt.in_process(emb, params)
    s = solvers.initial(part, case)
    h = case.transient.dt
    for _ in range(50):
        s, _ = ga.step(part, s, h, params, pt.step_inputs(None, s.index + 1, h))
        pt.commit(part, s.index, s.t)
    am, af, g, b = params.coefficients
    gp, bp = h * g * (1 - af) / (1 - am), h * h * b * (1 - af) / (1 - am)
    inputs = pt.step_inputs(None, s.index + 1, h)

    def aero_residual(x):
        a1 = ((1 - af) * x + af * s.qdd - am * s.a) / (1 - am)
        q1 = s.q + h * s.qd + h * h * ((0.5 - b) * s.a + b * a1)
        qd1 = s.qd + h * ((1 - g) * s.a + g * a1)
        ev = part.evaluate(q1, qd1, s.u, s.pose, s.t + h, with_mass=False, inputs=inputs)
        structural = part.structure.evaluate(q1, qd1, s.u, s.pose, s.t + h, with_mass=False)
        return ev.residual(x) - structural.residual(x), ev

    x0 = 2 * s.qdd - s.x_prev
    _, ev0 = aero_residual(x0)
    d = 1e-4 * max(np.linalg.norm(x0), 1.0) / np.sqrt(x0.size)
    D = np.column_stack([(aero_residual(x0 + d * e)[0] - aero_residual(x0 - d * e)[0]) / (2 * d)
                         for e in np.eye(x0.size)])
    S = pt._linearized_tangent(part, ev0, pt.coupling_of(part)._lin.jacobian, gp, bp)
    assert S is not None
    assert np.linalg.norm(S - D) < 5e-3 * np.linalg.norm(D)


def test_a_step_whose_iterates_keep_leaving_the_guard_says_so():
    """A guard no iterate can stay within (drift tolerance 1e-15) re-linearizes LINEARIZATIONS_PER_STEP
    times and stops the run with the guard named, not with a residual it never had."""
    case = load_case(resolve_case_path("hale_wing_aero"), ["transient.perturbation=1.0"])  # the wing moves
    emb, _, _ = solvers.build_system(case)
    server = pt.InflowServer(emb.aero, ga.AlphaParams.of(case.transient))
    asked = []

    def provider(req):
        asked.append(req.kind)
        return server(req)

    part = pt.partition(emb, provider, "predicted")
    pt.coupling_of(part).drift_tolerance = 1e-15
    res = solvers.simulate(case, part, duration=0.05, record_nodes=False)
    assert res.error is not None and "left the aero coupling's drift guard" in res.error
    assert "after each of 8 linearizations" in res.error and res.steps == 0
    assert asked.count(pt.LINEARIZE) == ga.LINEARIZATIONS_PER_STEP
