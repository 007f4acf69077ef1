"""A 1-cosine gust on a free flyer: the air at rest in G and the gust frozen in it, met where the body's
motion takes each strip (its G_y position), not at U t as a clamped wing in a freestream U meets it.

* On the trimmed aircraft, the gust at every strip is the uniform wind of the 1-cosine's value at that
  strip's G_y position (B's position plus the strip's offset), whatever the time: the wing meets it
  before the tail by their distance along the flight.
* Galilean: a wing hung from a body too heavy to accelerate, flying at 20 m/s through a gust in still air
  (aero.speed 25 m/s, which then sets nothing), is the clamped wing in a 20 m/s freestream through the
  same gust.  Convecting the gust at aero.speed instead would pass it 25 % too fast.
"""
from dataclasses import replace

import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers, trim as tr
from strainbeam_ros.core.model import Gust
from strainbeam_ros.core.system import Pose

COARSE = ["structure.members.0.elements=8", "structure.members.1.elements=8"]
GUST = Gust(amplitude=1.0, length=10.0, start=5.0)


@pytest.fixture(scope="module")
def aircraft():
    case = load_case(resolve_case_path("hale_aircraft"), COARSE)
    res = tr.trim(case)
    flying = tr.trimmed_case(case, res)
    system, _, _ = solvers.build_system(replace(flying, aero=replace(flying.aero, gust=GUST)))
    calm, _, _ = solvers.build_system(flying)
    return res, system, calm


def test_the_gust_at_each_strip_is_the_air_at_its_position_in_G(aircraft):
    res, system, calm = aircraft
    s0 = tr.initial_state(system, res)
    am = system.aero
    seen_wing = seen_tail = False
    for Y in (3.0, 9.0, 14.0, 19.0):  # B's position along the flight
        pose = Pose(zeta=s0.pose.zeta, P_B=np.array([0.0, Y, 0.0]))
        ev = system.evaluate(s0.q, s0.qd, s0.u, pose, 0.0, with_mass=False)
        later = system.evaluate(s0.q, s0.qd, s0.u, pose, 7.0, with_mass=False)
        np.testing.assert_array_equal(later.aero.alpha, ev.aero.alpha)  # the time does not enter, the place does
        # each strip's G_y position: B's plus its reference point's offset, rotated to G
        p_B = np.asarray(ev.kin.G)[am.strip_node, 0:3, 3]
        X = Y + (p_B @ pose.C_GB.T)[:, 1]
        w = np.asarray(GUST_SHAPE(X))
        for j in range(am.n_strips):
            still = calm.evaluate(s0.q, s0.qd, s0.u, pose, 0.0, with_mass=False,
                                  inputs={"wind": np.array([0.0, 0.0, w[j]])})
            assert ev.aero.alpha[j] == pytest.approx(still.aero.alpha[j], abs=1e-13)
        wing = am.strip_member < 2
        seen_wing |= bool(np.any(w[wing] > 0.1))
        seen_tail |= bool(np.any(w[~wing] > 0.1) and np.all(w[wing] == 0.0))
    assert seen_wing and seen_tail  # some position has the gust on the wing, a later one on the tail alone


def GUST_SHAPE(x):
    xi = (np.asarray(x) - GUST.start) / GUST.length
    return np.where((xi >= 0) & (xi <= 1), 0.5 * GUST.amplitude * (1 - np.cos(2 * np.pi * xi)), 0.0)


HEAVY = ["structure.point_masses=[{name: body, member: wing, s: 0.0, mass: 1.0e9, inertia: [1.0e9, 1.0e9, 1.0e9]}]"]
WING_GUST = "aero.gust={amplitude: 1.0, length: 8.0, start: 2.0}"


def test_a_heavy_body_through_a_gust_in_still_air_is_the_clamped_wing_in_the_wind():
    base = ["structure.gravity=[0.0, 0.0, 0.0]", "transient.duration=0.6", "transient.initial=rest", WING_GUST]
    clamped = load_case(resolve_case_path("hale_wing_aero"), base + ["aero.speed=20.0"])
    free = load_case(resolve_case_path("hale_wing_aero"),
                     base + ["structure.boundary=free", "body.velocity=[0.0, 20.0, 0.0]"] + HEAVY)
    assert free.aero.speed == 25.0  # the case's own speed: a free flyer's air does not move with it
    runs = []
    for case in (clamped, free):
        system, _, _ = solvers.build_system(case)
        r = solvers.simulate(case, system, record_nodes=False)
        assert r.error is None
        runs.append(np.asarray(r.tip_displacement))
    a, b = runs
    assert np.abs(a[:, 2]).max() > 0.01  # the gust moves the tip
    np.testing.assert_allclose(b, a, atol=1e-5 * np.abs(a).max())
