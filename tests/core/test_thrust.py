"""Thrust (loads.thrust): a follower force at a station with a commanded magnitude.  The static tip of a
cantilever under a tip thrust against the follower-load elastica and, for a small thrust, the dead-load
cantilever; the force's direction at the converged state is the tip frame's; a commanded thrust moves the
beam as the same thrust written in the case; the actuator's saturation, rate limit and schedule; the
case schema's one-line errors."""
from __future__ import annotations

import contextlib
import io
import math

import numpy as np
import pytest
import yaml
from scipy.integrate import quad
from scipy.optimize import brentq

from strainbeam_ros import cli
from strainbeam_ros.config import load_case
from strainbeam_ros.core import solvers
from strainbeam_ros.core.integrators import generalized_alpha as ga
from strainbeam_ros.core.system import Pose
from strainbeam_ros.core.thrust import ThrustActuators, scheduled

EI, L = 50.0, 1.0  # Table 1's flat bending rigidity and span; EA high: the inextensible elastica


def _tree(thrust, points=()) -> dict:
    return {
        "name": "thrust_cantilever",
        "structure": {
            "sections": {"s": {"stiffness": {"extension": 1.0e9, "torsion": 80.0, "flat_bending": EI,
                                             "edge_bending": 1250.0}, "mass": 0.1}},
            "members": [{"name": "beam", "length": L, "section": "s", "elements": 40}],
        },
        "loads": {"thrust": list(thrust), "points": list(points)},
        "static": {"load_steps": 4, "tolerance": 1e-12},
    }


def _case(tmp_path, thrust, points=(), name="case.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(_tree(thrust, points)))
    return load_case(p)


def _static(case, inputs=None):
    system, _, _ = solvers.build_system(case)
    return system, solvers.static(system, case.static, inputs=inputs)


def follower_elastica(P: float) -> tuple[float, float, float]:
    """(tip rotation, tip x, tip z) of an inextensible cantilever (EI, L) under an end force P that stays
    perpendicular to the tip: with phi = theta_L - theta, EI phi'' = P cos(phi), phi'(L) = phi(L) = 0, so
    phi'^2 = 2 P sin(phi) / EI and L sqrt(2P/EI) = int_0^theta_L dphi / sqrt(sin phi) (phi = psi^2 takes
    the end singularity out)."""
    def integral(th, g):
        return quad(lambda p: 2.0 * p * g(th - p * p) / math.sqrt(math.sin(p * p)) if p > 0 else 2.0 * g(th),
                    0.0, math.sqrt(th), epsabs=1e-14, epsrel=1e-13)[0]

    th = brentq(lambda th: integral(th, lambda a: 1.0) - L * math.sqrt(2 * P / EI), 1e-9, 3.0, xtol=1e-15)
    c = math.sqrt(EI / (2 * P))
    return th, c * integral(th, math.cos), c * integral(th, math.sin)


UP = {"name": "engine", "s": "tip", "direction": [0.0, 0.0, 1.0], "max_thrust": 200.0}


@pytest.mark.parametrize("P", [20.0, 80.0])
def test_tip_thrust_bends_the_cantilever_as_the_follower_elastica(tmp_path, P):
    system, r = _static(_case(tmp_path, [dict(UP, thrust=P)]))
    tip = system.asm.tip_node(0)
    G = r.kin.G[tip]
    th, x, z = follower_elastica(P)
    assert abs(math.atan2(G[2, 0], G[0, 0]) - th) < 1e-3 * th  # the tip tangent w_x turned up by theta_L
    np.testing.assert_allclose(G[[0, 2], 3], [x, z], rtol=0, atol=5e-4 * L)
    # the dead force of the same size ends elsewhere (the follower's tip turns further than a dead load
    # lets it): what is measured is the follower
    _, rd = _static(_case(tmp_path, [], [{"s": "tip", "force": [0.0, 0.0, P]}], "dead.yaml"))
    Gd = rd.kin.G[tip]
    assert abs(math.atan2(Gd[2, 0], Gd[0, 0]) - th) > 5e-3 * th  # five times the tolerance above


def test_small_tip_thrust_is_the_linear_cantilever(tmp_path):
    P = 0.01
    system, r = _static(_case(tmp_path, [dict(UP, thrust=P)]))
    G = r.kin.G[system.asm.tip_node(0)]
    assert G[2, 3] == pytest.approx(P * L**3 / (3 * EI), rel=1e-3)  # P L^3 / 3 EI
    assert math.atan2(G[2, 0], G[0, 0]) == pytest.approx(P * L**2 / (2 * EI), rel=1e-3)  # P L^2 / 2 EI


def test_the_thrust_at_the_converged_state_points_along_the_tip_frame(tmp_path):
    """At the converged state the generalized forces of the thrust equal those of a dead force G_tip d T:
    the force applied is the tip frame's direction times the thrust, to 1e-9."""
    T, d = 60.0, np.array([0.0, 0.6, 0.8])
    case = _case(tmp_path, [dict(UP, thrust=T, direction=d.tolist())])
    system, r = _static(case)
    R_tip = r.kin.G[system.asm.tip_node(0), 0:3, 0:3]
    assert np.linalg.norm(R_tip - np.eye(3)) > 0.5  # the tip has turned: w at the tip is not B's
    dead = _case(tmp_path, [], [{"s": "tip", "force": (T * R_tip @ d).tolist()}], "dead.yaml")
    dsys, _, _ = solvers.build_system(dead)
    z = np.zeros(system.nq)

    def f(sysm):
        return sysm.evaluate(r.q, z, np.zeros(sysm.nu), Pose(), 0.0, with_mass=False, dynamic=False).f

    ff, fd = f(system), f(dsys)
    scale = np.linalg.norm(system.K_q @ r.q)
    assert np.linalg.norm(ff - fd) <= 1e-9 * scale
    assert np.linalg.norm(ff) <= 1e-9 * scale  # and it is the equilibrium of that force


def test_a_commanded_thrust_is_the_case_thrust(tmp_path):
    """The run-time path (core.thrust -> inputs point_forces) applies what the same thrust in the case does."""
    idle = _case(tmp_path, [dict(UP, thrust=0.0)], name="idle.yaml")
    act = ThrustActuators(idle)
    assert act.command("engine", 40.0) == 40.0
    act.advance(0.0, 1e-3)
    _, commanded = _static(idle, inputs={"point_forces": act.point_forces()})
    _, written = _static(_case(tmp_path, [dict(UP, thrust=40.0)]))
    np.testing.assert_allclose(commanded.eps, written.eps, rtol=0, atol=1e-12)
    assert np.abs(written.eps).max() > 0.1


def test_the_actuator_saturates_rate_limits_and_follows_the_schedule(tmp_path):
    case = _case(tmp_path, [
        dict(UP, name="a", thrust=10.0, min_thrust=5.0, max_thrust=50.0, max_rate=100.0),
        dict(UP, name="b", thrust=20.0, max_thrust=30.0, time={"kind": "ramp", "start": 0.1, "duration": 0.2}),
    ])
    act = ThrustActuators(case)
    dt = 0.01
    np.testing.assert_array_equal(act.applied, [10.0, 0.0])  # b ramps from 0 at t = 0.1 s
    assert act.command("a", 80.0) == 50.0 and act.clipped == 1  # saturated at max_thrust, not refused
    seen = []
    for n in range(1, 61):
        act.advance(n * dt, dt)
        seen.append(act.applied.copy())
    seen = np.array(seen)
    # a: 100 N/s from 10 N: 1 N per step, 50 N (the limit) after 40 steps and held there
    np.testing.assert_allclose(seen[:40, 0], 10.0 + np.arange(1, 41), rtol=0, atol=1e-12)
    assert np.all(seen[39:, 0] == 50.0)
    # b follows its schedule (no rate limit on the case's own history): 0 until 0.1 s, 20 N from 0.3 s
    np.testing.assert_allclose(seen[:, 1], [scheduled(case, n * dt)[1] for n in range(1, 61)], rtol=0, atol=1e-12)
    assert seen[9, 1] == 0.0 and seen[19, 1] == pytest.approx(10.0) and seen[-1, 1] == 20.0
    assert act.command("b", -3.0) == 0.0 and act.clipped == 2  # below min_thrust (default 0)
    act.advance(0.61, dt)
    assert act.applied[1] == 0.0  # no max_rate: the command at once
    np.testing.assert_array_equal(act.point_forces()[0], [0.0, 0.0, 50.0])
    act.reset(0.0)
    np.testing.assert_array_equal(act.applied, [10.0, 0.0])


def test_default_direction_is_forward_and_thrust_defaults_to_min(tmp_path):
    case = _case(tmp_path, [{"name": "prop", "s": 0.5, "max_thrust": 10.0, "min_thrust": 1.0}])
    th, pl = case.thrust[0], case.point_loads[0]
    assert th.direction == (0.0, 1.0, 0.0) and th.thrust == 1.0  # w_y: toward the leading edge
    assert pl.follower and pl.force == (0.0, 1.0, 0.0) and pl.s == 0.5 and pl.name == "prop"


@pytest.mark.parametrize("entry, key, words", [
    (dict(UP, direction=[0.0, 0.0, 2.0]), "loads.thrust.0.direction", "must be a unit vector"),
    (dict(UP, min_thrust=10.0, max_thrust=5.0), "loads.thrust.0.max_thrust", "must exceed min_thrust"),
    (dict(UP, thrust=300.0), "loads.thrust.0.thrust", "must be <= 200"),
    (dict(UP, max_rate=0.0), "loads.thrust.0.max_rate", "must be positive"),
    (dict(UP, member="wing"), "loads.thrust.0.member", "no member named 'wing'"),
    (dict(UP, s=2.0), "loads.thrust.0.s", "off the beam"),
    (dict(UP, name="my engine"), "loads.thrust.0.name", "valid ROS name"),
    (dict(UP, time={"kind": "sine"}), "loads.thrust.0.time.kind", "must be one of constant, step, ramp"),
    (dict(UP, min_thrust=1.0, time={"kind": "ramp", "duration": 1.0}), "loads.thrust.0.time.kind",
     "below min_thrust"),
    ({k: v for k, v in UP.items() if k != "max_thrust"}, "loads.thrust.0.max_thrust", "is required"),
    (dict(UP, power=3.0), "loads.thrust.0.power", "unknown key"),
])
def test_bad_thrust_gives_one_line_and_exit_2(tmp_path, entry, key, words):
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(_tree([entry])))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["static", str(path), "--json"])
    err = err.getvalue()
    assert code == cli.EXIT_CONFIG
    assert err.count("\n") == 1 and f": {key}: " in err and words in err, err
    assert "Traceback" not in err and out.getvalue() == ""


def test_an_engine_cannot_share_a_point_loads_name(tmp_path):
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(_tree([dict(UP, name="tip_force")], [{"name": "tip_force", "s": "tip"}])))
    with pytest.raises(Exception, match=r"loads\.thrust\.0\.name: duplicate name 'tip_force'"):
        load_case(path)


def test_simulate_applies_the_schedule_as_the_solver_nodes_actuators_do(tmp_path):
    """`simulate` (compiled blocks, the case's point loads and their time rows) and the node's per-step path
    (ThrustActuators uncommanded -> point_forces) give one history; the ramp is what moves the tip."""
    tree = _tree([dict(UP, thrust=30.0, time={"kind": "ramp", "start": 0.002, "duration": 0.005}),
                  {"name": "pusher", "s": 0.5, "thrust": 1.0, "max_thrust": 5.0}])
    tree["structure"]["sections"]["s"]["inertia"] = {"torsion": 1.3e-4, "flat_bending": 5e-6, "edge_bending": 1.25e-4}
    tree["transient"] = {"duration": 0.012, "dt": 1e-3}
    path = tmp_path / "ramp.yaml"
    path.write_text(yaml.safe_dump(tree))
    case = load_case(path)
    system, _, _ = solvers.build_system(case)
    embedded = np.array(solvers.simulate(case, system, record_nodes=False).tip_position)
    act = ThrustActuators(case)
    s = solvers.initial(system, case)
    p, dt = ga.AlphaParams.of(case.transient), case.transient.dt
    tip = system.asm.tip_node(0)
    z = [0.0]
    applied = []
    for _ in range(12):
        act.advance(s.t + dt, dt)
        applied.append(act.applied[0])
        s, info = ga.step(system, s, dt, p, {"point_forces": act.point_forces()})
        z.append(info.evaluation.kin.p[tip, 2])
    np.testing.assert_allclose(applied, 30.0 * np.clip((np.arange(1, 13) * dt - 0.002) / 0.005, 0, 1), atol=1e-12)
    assert embedded.shape[0] == 13
    np.testing.assert_allclose(embedded[:, 2], z, rtol=0, atol=1e-12)
    assert embedded[-1, 2] > 1e-4


def test_two_engines_push_the_free_beam_with_their_thrust():
    """Newton's second law through the follower path: on the free 6 m beam (paper III.B) an engine on each
    half, forward (w_y of the right half, -w_y of the left one, swept by pi), makes the linear momentum grow
    as 2 T t along the flight direction B_y, to the sub-iterations' tolerance."""
    from strainbeam_ros.config import resolve_case_path

    engines = [{"name": "right_engine", "member": "right", "s": 1.5, "thrust": 1.0, "max_thrust": 10.0},
               {"name": "left_engine", "member": "left", "s": 1.5, "direction": [0, -1, 0], "thrust": 1.0,
                "max_thrust": 10.0}]
    case = load_case(resolve_case_path("free_beam_6m"),
                     ["loads.points=[]", f"loads.thrust={yaml.safe_dump(engines, default_flow_style=True).strip()}",
                      "transient.duration=0.1"])
    system, _, _ = solvers.build_system(case)
    res = solvers.simulate(case, system, record_nodes=False)
    P, t = np.array(res.momentum), np.array(res.t)
    np.testing.assert_allclose(P - P[0], 2.0 * t[:, None] * np.array([0.0, 1.0, 0.0]), rtol=0,
                               atol=1e-6 * np.linalg.norm(P[-1]))
    assert np.linalg.norm(P[-1]) == pytest.approx(0.2, rel=1e-5)  # 2 N for 0.1 s
