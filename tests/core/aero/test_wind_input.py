"""A commanded uniform wind (aero.wind_input, inputs["wind"] in G) changes the relative flow as
the kinematics say: an upward wind w raises each strip's angle of attack by atan(w / U)."""
import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers
from strainbeam_ros.core import structure as stc


@pytest.fixture(scope="module")
def wing():
    case = load_case(resolve_case_path("hale_wing_aero"), ["aero.wind_input=true",
                                                            "structure.members.0.root.pitch=0"])
    system, _, _ = solvers.build_system(case)
    return case, system


@pytest.mark.parametrize("w", [0.5, -1.0, 2.0])
def test_upward_wind_raises_the_angle_of_attack_by_atan_w_over_u(wing, w):
    case, system = wing
    k = stc.kinematics(system.asm, system.asm.eps0, np.zeros(system.asm.n_eps))
    am = system.aero
    lam = np.zeros(am.n_states)
    calm = am.evaluate(k, np.zeros(0), lam, 0.0, np.eye(3))
    windy = am.evaluate(k, np.zeros(0), lam, 0.0, np.eye(3), wind=np.array([0.0, 0.0, w]))
    U = case.aero.speed
    assert np.allclose(calm.alpha, 0.0, atol=1e-12)
    assert np.allclose(windy.alpha, np.arctan2(w, U), atol=1e-12)
    # quasi-steady lift with lambda = 0: 2 pi rho b V^2 sin(alpha) cos(alpha)-free form of Eq. 13 grows with w
    assert np.all(np.sign(windy.lift) == np.sign(w))


def test_static_state_with_a_head_wind_equals_the_state_at_the_higher_speed(wing):
    case, system = wing
    pitched = load_case(resolve_case_path("hale_wing_aero"))  # 2 deg root pitch: lift to compare
    sys_a, _, _ = solvers.build_system(pitched)
    fast = load_case(resolve_case_path("hale_wing_aero"), ["aero.speed=26.0"])
    sys_b, _, _ = solvers.build_system(fast)
    # the freestream comes from ahead (along -G_y): a 1 m/s head wind is 1 m/s more airspeed
    a = solvers.static(sys_a, pitched.static, inputs={"wind": np.array([0.0, -1.0, 0.0])})
    b = solvers.static(sys_b, fast.static)
    tip = sys_a.asm.tip_node(pitched.tip_member)
    assert a.kin.p[tip] == pytest.approx(b.kin.p[tip], abs=1e-9)
    assert a.kin.p[tip][2] > 4.5  # more lift than at 25 m/s (4.41 m)
