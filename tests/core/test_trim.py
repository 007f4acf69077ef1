"""Steady level flight of the conventional HALE aircraft (core/trim.py, config/cases/hale_aircraft.yaml).

* At trim the aircraft is in equilibrium: the resultant of the strip loads, the engine's thrust and the
  weight m g (m from the case's masses, not from the solver's mass matrix) add to zero in G: lift =
  weight, thrust = drag, no side force; and the inflow is steady at lambda = 0.
* The rigid aircraft against strip theory in closed form: on a rigid flat plate Eq. 13's steady lift and
  drag add to a force normal to the chord, pi rho c U^2 sin(theta) per length, acting at the quarter chord;
  with the tail's share from the pitching-moment balance (its arm from the solution, the rest from the
  geometry) the wing's sin(theta) follows.
* Flexible against rigid (drag off, as in Patil et al.'s comparison): the bent wing's lift tilts inboard,
  so the flexible aircraft needs the larger root angle of attack, with a tip deflection of metres.
* A transient started from the trim state stays there: the trim is the equations' steady state.
"""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers, structure as stc
from strainbeam_ros.core import trim as tr
from strainbeam_ros.core.integrators import generalized_alpha as ga

G = 9.80665
MASS = 2 * 16.0 * 0.75 + 10.0 * 0.08 + 2 * 2.5 * 0.08 + 2.5 * 0.08 + 50.0  # wing, boom, tails, payload


def _case(*extra):
    return load_case(resolve_case_path("hale_aircraft"), list(extra))


@pytest.fixture(scope="module")
def flexible():
    case = _case()
    return case, tr.trim(case)


def test_lift_equals_weight_and_thrust_equals_drag_at_trim(flexible):
    case, res = flexible
    W = MASS * G
    assert res.weight == pytest.approx(W, rel=1e-12)
    total = res.aero_force + res.thrust_force + np.array([0.0, 0.0, -W])
    np.testing.assert_allclose(total, 0.0, atol=1e-7 * W)
    lift, drag = res.aero_force[2], -res.aero_force[1]
    assert lift + res.thrust_force[2] == pytest.approx(W, rel=1e-9)
    assert res.thrust_force[1] == pytest.approx(drag, rel=1e-7)
    assert drag > 0.01 * W  # there is drag to balance
    assert res.residual < 1e-9
    assert np.abs(res.body_residual).max() < 1e-6 * W  # the lateral rows too, by symmetry
    assert res.inflow_residual == 0.0  # steady inflow: lambda = 0 satisfies Eq. 14


def test_rigid_trim_is_strip_theory_with_the_tails_share_from_the_moment_balance():
    case = _case()
    res = tr.trim(case, rigid=True)
    rho, U, theta = case.aero.density, res.speed, res.pitch
    am_strip_member = np.array([m for m in case.aero.members for _ in range(case.structure.members[m].elements)])
    wing = np.isin(am_strip_member, (0, 1))
    tail = np.isin(am_strip_member, (3, 4))
    # a rigid wing: every strip at the body's angle of attack
    assert np.abs(np.abs(res.strip_alpha[wing]) - theta).max() < 1e-4 * theta
    # the tail's force and moment about B's origin, from its strips (B frame, lumped as the solver does)
    ds = np.concatenate([np.full(case.structure.members[m].elements, case.structure.members[m].length
                                 / case.structure.members[m].elements) for m in case.aero.members])
    p = np.array([res.kin.G[stc.assemble(case).node_offsets[m] + 1 + 2 * e, :3, 3]
                  for m in case.aero.members for e in range(case.structure.members[m].elements)])
    F_t = (res.strip_forces[tail] * ds[tail, None]).sum(0)
    M_t = (np.cross(p[tail], res.strip_forces[tail]) * ds[tail, None] + res.strip_moments[tail] * ds[tail, None]).sum(0)
    arm = -M_t[0] / F_t[2]
    assert 9.5 < arm < 10.5  # the tail's centre of pressure is near the boom's end
    # closed form: N_w = pi rho c U^2 sin(theta) over the 32 m wing, with Eq. 13's moment about the mid-chord
    # axis (on the B_x axis) pi rho b^2 U^2 sin(theta) cos(theta) = 0.25 m cos(theta) N_w; gravity's pitching moment from the geometry (boom centroid 5 m aft, tails 10 m aft, fin 1.25 m up)
    W = MASS * G
    my, mz = -(0.8 * 5.0 + 0.6 * 10.0), 0.2 * 1.25  # sum m y, sum m z

    def moment_gravity(th):
        return -G * np.cos(th) * my + G * np.sin(th) * mz

    def closed(th):  # N_w + F_t = W cos(th), 0.25 cos(th) N_w - arm F_t + M_g = 0, F_t eliminated
        N_w = np.pi * rho * 1.0 * U * U * 32.0 * np.sin(th)
        return N_w * (1.0 + 0.25 * np.cos(th) / arm) - W * np.cos(th) + moment_gravity(th) / arm

    from scipy.optimize import brentq
    theta_closed = brentq(closed, 0.01, 0.5)
    assert theta == pytest.approx(theta_closed, rel=1e-4)
    # the tail's share: without it the wing alone would need C_L = W / (q S)
    wing_only = np.arcsin(W / (np.pi * rho * U * U * 32.0))
    assert abs(theta - wing_only) > 0.02 * theta
    assert res.thrust > 0 and res.elevator < 0  # the tail is unloaded by trailing edge up


def test_the_flexible_aircraft_needs_a_larger_root_angle_of_attack():
    # Eq. 13's drag off, as in Patil et al.'s and AeroBeams' comparisons (docs/trim.md: with it, the drag
    # on the upward-bent wing twists it nose up, and the trend reverses)
    case = _case("aero.drag=false")
    flex, rigid = tr.trim(case), tr.trim(case, rigid=True)
    assert flex.root_aoa > 1.1 * rigid.root_aoa
    asm = flex.kin.asm
    tip = asm.tip_node(case.tip_member)
    rise = flex.kin.p[tip, 2]
    assert 3.0 < rise < 12.0  # metres: the 16 m half wing bends up by about half its length
    assert abs(rigid.kin.p[tip, 2]) < 1e-2
    assert abs(flex.thrust) < 1e-6 * flex.weight  # no drag, no thrust


@pytest.mark.parametrize("modes", [None])
def test_a_transient_from_the_trim_state_stays_there(flexible, modes):
    case0, res = flexible
    case = tr.trimmed_case(case0, res)
    system, _, _ = solvers.build_system(case)
    state = tr.initial_state(system, res)
    params = ga.AlphaParams.of(case.transient)
    asm = system.asm
    tip = asm.tip_node(case.tip_member)

    def tip_height(s):
        return stc.kinematics(asm, system.eps(s.q)).p[tip, 2]

    z0 = tip_height(state)
    worst = np.zeros(3)
    for s, info in solvers.trajectory(system, state, 0.01, 100, params):
        v_G = s.pose.C_GB @ s.u[:3]
        pitch = 2.0 * np.arctan2(s.pose.zeta[1], s.pose.zeta[0])
        worst = np.maximum(worst, [np.linalg.norm(v_G - [0.0, res.speed, 0.0]) / res.speed,
                                   abs(pitch - res.pitch) / res.pitch, abs(tip_height(s) - z0) / z0])
    assert s.t == pytest.approx(1.0)
    assert worst.max() < 1e-3, worst
    assert z0 > 1.0  # a deformed state, held
