"""Loads commanded at run time (structure.AppliedLoad, the loads/external topic's core form)."""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers
from strainbeam_ros.core import structure as stc


@pytest.fixture(scope="module")
def beam():
    case = load_case(resolve_case_path("cantilever_1m"), ["loads.points=[]", "structure.gravity=[0,0,0]"])
    system, _, _ = solvers.build_system(case)
    return case, system


def _tip_z(case, system, loads):
    r = solvers.static(system, case.static, inputs={"applied_loads": loads})
    return r.kin.p[system.asm.tip_node(case.tip_member), 2]


@pytest.mark.parametrize("a", [1.0, 0.5, 0.4625, 0.2131])  # on a node, and between nodes
def test_small_point_load_anywhere_gives_the_euler_bernoulli_tip_deflection(beam, a):
    case, system = beam
    EI = system.asm.K[2, 2] / system.asm.chains[0].ds  # flat bending stiffness (element K = ds * stiffness)
    P, L = 1e-3, 1.0
    z = _tip_z(case, system, [stc.AppliedLoad(0, a, force=(0.0, 0.0, P))])
    exact = P * a * a * (3 * L - a) / (6 * EI)
    assert z == pytest.approx(exact, rel=2e-3)


def test_dead_and_follower_loads_differ_as_the_beam_rotates(beam):
    case, system = beam
    dead = [stc.AppliedLoad(0, 1.0, force=(0.0, 0.0, 50.0))]
    follow = [stc.AppliedLoad(0, 1.0, force=(0.0, 0.0, 50.0), follower=True)]
    zd, zf = _tip_z(case, system, dead), _tip_z(case, system, follow)
    # a follower force stays normal to the bent tip and bends it further than the vertical dead one,
    # as much as the elasticas by shooting say (EI = 50 N m^2, 1 m: 0.30172 m dead, 0.32064 m follower)
    from test_statics import _elastica_tip
    assert zd == pytest.approx(-_elastica_tip(50.0)[1], rel=2e-3)
    assert zf == pytest.approx(-_elastica_tip(50.0, follower=True)[1], rel=2e-3)
