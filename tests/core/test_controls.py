"""Controls linking several control surfaces (aero.controls) on the conventional HALE (hale_aircraft.yaml):
ailerons linked antisymmetrically, the elevator's two halves, and the rudder.

* The gains are trailing edge down in B: on the left halves (rolled by pi, w_z down) the surface's own
  deflection takes the opposite sign, as the trim's elevator does.
* `elevator` at the trim's value is the trimmed aircraft (same residual): trim and control agree.
* Antisymmetric aileron on the symmetric trimmed aircraft: a rolling moment (right wing up for +), of the
  size thin-airfoil flap theory gives the outer wing (Theodorsen's T10, less than the flat-wing value: the
  bent wing's lift tilts inboard), and no change of lift or pitching moment to first order (their part odd
  in the deflection vanishes by the aircraft's mirror symmetry).
* Rudder: a side force along the fin's normal w_z = -B_x for +, and the yawing moment of that force on the
  boom's arm (nose right); lift and pitch again unchanged to first order.
"""
import numpy as np
import pytest

from strainbeam_ros.config import ConfigError, load_case, resolve_case_path
from strainbeam_ros.core import solvers, structure as stc, trim as tr
from strainbeam_ros.core.aero.strips import control_links, surface_deflections

COARSE = ["structure.members.0.elements=8", "structure.members.1.elements=8"]
DELTA = 0.05  # rad


@pytest.fixture(scope="module")
def trimmed():
    case = load_case(resolve_case_path("hale_aircraft"), COARSE)
    res = tr.trim(case)
    system, _, _ = solvers.build_system(tr.trimmed_case(case, res))
    return case, res, system, tr.initial_state(system, res)


def _resultant(system, s, deflections=None):
    """Aerodynamic force and moment about B's origin, in B, at the state s with these commands."""
    ev = system.evaluate(s.q, s.qd, s.u, s.pose, s.t, with_mass=False,
                         inputs={"deflections": deflections} if deflections else None)
    _, QB = stc.node_loads_generalized(ev.kin, ev.aero.node_forces, ev.aero.node_moments)
    return QB[:3], QB[3:], ev


def _odd(system, s, name):
    """The part of the aero resultant odd in the control's deflection: (F(+d) - F(-d)) / 2, (M ...)."""
    Fp, Mp, _ = _resultant(system, s, {name: (DELTA, 0.0)})
    Fm, Mm, _ = _resultant(system, s, {name: (-DELTA, 0.0)})
    return 0.5 * (Fp - Fm), 0.5 * (Mp - Mm)


def test_gains_are_trailing_edge_down_in_B(trimmed):
    case, _, system, _ = trimmed
    links = control_links(system.asm, case.aero)
    names = [cs.name for cs in case.aero.control_surfaces]
    d = dict(zip(names, surface_deflections(case.aero, links, {"aileron": (0.1, 0.3)})))
    # right trailing edge down, left up in B: the left half flies rolled by pi, so its own deflection is +
    np.testing.assert_allclose(d["aileron_right"], (0.1, 0.3))
    np.testing.assert_allclose(d["aileron_left"], (0.1, 0.3))
    d = dict(zip(names, surface_deflections(case.aero, links, {"elevator": (0.1, 0.0)})))
    np.testing.assert_allclose([d["elevator_right"][0], d["elevator_left"][0]], [0.1, -0.1])
    # a control takes over its surfaces; the others keep the case's deflection; limits clip
    d = dict(zip(names, surface_deflections(case.aero, links, {"aileron": (0.9, 0.0), "elevator_right": (0.2, 0.0)})))
    assert d["aileron_right"][0] == 0.5 and d["elevator_right"][0] == 0.2 and d["rudder"][0] == 0.0


def test_the_elevator_control_at_the_trims_value_is_the_trim(trimmed):
    case, res, system, s = trimmed
    assert tr.controls(case, stc.assemble(case)).elevator == (("elevator_right", 1.0), ("elevator_left", -1.0))
    f0 = system.evaluate(s.q, s.qd, s.u, s.pose, 0.0, with_mass=False).f
    f1 = system.evaluate(s.q, s.qd, s.u, s.pose, 0.0, with_mass=False,
                         inputs={"deflections": {"elevator": (res.elevator, 0.0)}}).f
    np.testing.assert_array_equal(f1, f0)
    assert np.abs(f0).max() < 1e-6 * res.weight  # the trim's state is steady


def test_antisymmetric_aileron_rolls_without_changing_lift_or_pitch(trimmed):
    case, res, system, s = trimmed
    F, M = _odd(system, s, "aileron")
    W, chord = res.weight, case.aero.chord
    # rolling moment about the flight axis B_y: right wing up is negative about B_y
    assert M[1] < 0.0
    # thin-airfoil flap lift, L' = rho V^2 b (2 T10) delta (Theodorsen; 0.6 of the angle-of-attack slope for
    # a 25 % flap), on the outer 4 m of each half, on the flat wing's arms: the bent wing's is smaller
    c = 2 * 0.75 - 1
    T10 = np.sqrt(1 - c * c) + np.arccos(c)
    V = np.linalg.norm(res.v_B)
    flat = 2 * case.aero.density * V * V * 0.5 * chord * 2 * T10 * DELTA * 0.5 * (16.0 ** 2 - 12.0 ** 2)
    assert 0.5 * flat < -M[1] < flat
    # lift (B_z), forward force and pitching moment (about B_x): zero to first order, by symmetry
    assert abs(F[2]) < 1e-9 * W and abs(F[1]) < 1e-9 * W
    assert abs(M[0]) < 1e-9 * W * chord
    assert -M[1] > 1e-3 * W * chord  # while the roll is no round-off


def test_rudder_gives_a_side_force_and_yaws_the_nose_right(trimmed):
    case, res, system, s = trimmed
    F, M = _odd(system, s, "rudder")
    W, chord = res.weight, case.aero.chord
    assert F[0] < 0.0  # along the fin's normal w_z = -B_x: the tail pushed left
    assert M[2] < 0.0  # about B_z (up): the nose turns from B_y toward B_x, right
    arm = M[2] / F[0]
    assert 9.5 < arm < 10.6  # the fin sits at the end of the 10 m boom
    assert abs(F[2]) < 1e-9 * W and abs(M[0]) < 1e-9 * W * chord
    assert -F[0] > 1e-4 * W


@pytest.mark.parametrize("controls, key, words", [
    ("[{name: elevator_right, surfaces: [{surface: rudder}]}]", "aero.controls.0.name", "already names"),
    ("[{name: a, surfaces: []}]", "aero.controls.0.surfaces", "at least one"),
    ("[{name: a, surfaces: [{surface: flap}]}]", "aero.controls.0.surfaces.0.surface", "no control surface named 'flap'"),
    ("[{name: a, surfaces: [{surface: rudder}, {surface: rudder, gain: 2.0}]}]", "aero.controls.0.surfaces.1.surface",
     "already linked"),
    ("[{name: a, surfaces: [{surface: rudder, gain: 0.0}]}]", "aero.controls.0.surfaces.0.gain", "must not be 0"),
    ("[{name: a, surfaces: [{surface: rudder}], min_deflection: 0.2, max_deflection: 0.1}]",
     "aero.controls.0.max_deflection", "must exceed"),
    ("[{name: a, surfaces: [{surface: rudder, gian: 1.0}]}]", "aero.controls.0.surfaces.0.gian", "unknown key"),
])
def test_bad_controls_are_one_line_naming_the_key(controls, key, words):
    with pytest.raises(ConfigError) as e:
        load_case(resolve_case_path("hale_aircraft"), [f"aero.controls={controls}"])
    msg = str(e.value)
    assert "\n" not in msg and f": {key}: " in msg and words in msg


def test_duplicate_surface_names_are_refused():
    with pytest.raises(ConfigError, match=r"aero\.control_surfaces\.1\.name: duplicate control surface name"):
        load_case(resolve_case_path("hale_aircraft"),
                  ["aero.control_surfaces=[{name: e, member: htail_right, hinge: 0.75}, "
                   "{name: e, member: htail_left, hinge: 0.75}]", "aero.controls=[]"])
