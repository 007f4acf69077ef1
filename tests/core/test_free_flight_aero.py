"""Aerodynamics on a free-flying structure: the air at rest in G, the body's own velocity making the relative
wind (Eq. 17 with the strips' loads of Eq. 13-16).  Galilean check: a wing hung from a body so heavy that
it cannot accelerate, flying at U into still air, is the clamped wing in a freestream U."""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers

HEAVY = ["structure.point_masses=[{name: body, member: wing, s: 0.0, mass: 1.0e9, inertia: [1.0e9, 1.0e9, 1.0e9]}]"]


def _case(free: bool, extra=()):
    base = ["structure.gravity=[0.0, 0.0, 0.0]", "transient.duration=0.4"]
    if free:
        base += ["structure.boundary=free"] + HEAVY
    return load_case(resolve_case_path("hale_wing_aero"), base + list(extra))


def test_a_heavy_body_flying_into_still_air_is_the_clamped_wing_in_the_wind():
    runs = []
    for free in (False, True):
        case = _case(free, ["transient.initial=rest", "transient.perturbation=0.5"])
        system, _, _ = solvers.build_system(case)
        r = solvers.simulate(case, system, record_nodes=False)
        assert r.error is None
        runs.append(np.asarray(r.tip_displacement))
    clamped, free = runs
    assert np.abs(clamped).max() > 0.05  # the wing does move: a 0.5 m/s tip kick, LCO speed
    # the body's frame moves at U (and by a 1e-9 share of the wing's loads): the tip relative to it matches
    np.testing.assert_allclose(free, clamped, atol=1e-6 * np.abs(clamped).max())


def test_the_body_flies_forward_at_the_aero_speed_by_default():
    case = _case(True)
    assert case.body.velocity == (0.0, case.aero.speed, 0.0)
    given = _case(True, ["body.velocity=[0.0, 20.0, 0.0]"])
    assert given.body.velocity == (0.0, 20.0, 0.0)


def test_the_aero_node_coupling_refuses_a_free_flyer_in_one_line():
    from strainbeam_ros.core.aero import partitioned
    from strainbeam_ros.core.integrators import generalized_alpha as ga

    case = _case(True)
    system, _, _ = solvers.build_system(case)
    with pytest.raises(ValueError, match="aero_mode embedded") as e:
        partitioned.in_process(system, ga.AlphaParams.of(case.transient))
    assert "\n" not in str(e.value)
