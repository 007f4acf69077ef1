"""Per-member chords and reference axes (`aero.planform`): each strip takes its member's semichord b and
midchord offset d in Eq. 13-15.  Steady strip check on two clamped wings side by side at the same root
pitch in the same freestream: the lift per length is Eq. 13's quasi-steady one, pi rho c U^2 sin(a) cos(a)
(C_L = 2 pi sin(a) cos(a) on the strip's own chord c), and the moment about the reference axis is
pi rho b U^2 sin(a) cos(a) (b + 2 d): zero on an axis at the quarter chord, the thin airfoil's
aerodynamic centre."""
import numpy as np
import pytest

from strainbeam_ros.config import ConfigError, load_case
from strainbeam_ros.core import solvers
from strainbeam_ros.core.system import Pose

ALPHA = 0.05

CASE = f"""
name: two_chords
structure:
  sections:
    s: {{stiffness: {{extension: 1.0e8, torsion: 1.0e4, flat_bending: 2.0e4, edge_bending: 4.0e6}}, mass: 0.75}}
  members:
    - {{name: wide, length: 4.0, section: s, elements: 4, root: {{pitch: {ALPHA}}}}}
    - {{name: narrow, length: 4.0, section: s, elements: 4, root: {{position: [0.0, 5.0, 0.0], pitch: {ALPHA}}}}}
aero:
  speed: 20.0
  density: 0.1
  chord: 1.0
  planform:
    - {{member: narrow, chord: 0.4, reference_axis: 0.25}}
"""


def _case(tmp_path, text=CASE):
    p = tmp_path / "two_chords.yaml"
    p.write_text(text)
    return load_case(p)


def test_lift_per_length_is_proportional_to_each_members_chord(tmp_path):
    case = _case(tmp_path)
    system, _, _ = solvers.build_system(case)
    ev = system.evaluate(np.zeros(system.nq), np.zeros(system.nq), np.zeros(system.nu), Pose(), 0.0,
                         with_mass=False, dynamic=False)
    am, aev = system.aero, ev.aero
    rho, U = case.aero.density, case.aero.speed
    sc = np.sin(ALPHA) * np.cos(ALPHA)
    chord = np.where(am.strip_member == 0, 1.0, 0.4)
    np.testing.assert_allclose(aev.lift, np.pi * rho * chord * U * U * sc, rtol=1e-12)
    wide, narrow = aev.lift[am.strip_member == 0], aev.lift[am.strip_member == 1]
    np.testing.assert_allclose(narrow / wide, 0.4, rtol=1e-12)
    # moment about each member's own axis, resolved on w_x: mid-chord (d = 0) and quarter chord (zero)
    m_x = np.einsum("ki,ki->k", aev.strip_moments, aev.w_x)
    b = 0.5 * chord
    d = np.where(am.strip_member == 0, 0.0, -0.25 * 0.4)
    np.testing.assert_allclose(m_x, np.pi * rho * b * U * U * sc * (b + 2 * d), atol=1e-12 * aev.lift.max())
    assert abs(m_x[am.strip_member == 0]).min() > 0.1  # the mid-chord axis does carry a moment


def test_planform_names_a_lifting_member_once(tmp_path):
    with pytest.raises(ConfigError, match=r"aero\.planform\.0\.member: no member named 'tail'"):
        _case(tmp_path, CASE.replace("member: narrow, chord", "member: tail, chord"))
    twice = CASE + "    - {member: narrow, chord: 0.3}\n"
    with pytest.raises(ConfigError, match=r"aero\.planform\.1\.member: member 'narrow' is already in aero\.planform"):
        _case(tmp_path, twice)
    with pytest.raises(ConfigError, match=r"aero\.planform\.0\.chord: must be positive"):
        _case(tmp_path, CASE.replace("chord: 0.4", "chord: -0.4"))
    lifting = CASE.replace("  chord: 1.0\n", "  chord: 1.0\n  members: [wide]\n")
    with pytest.raises(ConfigError, match=r"aero\.planform\.0\.member: member 'narrow' is not a lifting member"):
        _case(tmp_path, lifting)


@pytest.mark.parametrize("drag", [True, False])
def test_steady_force_is_normal_to_the_chord_with_drag_and_to_the_wind_without(tmp_path, drag):
    # Eq. 13's steady d_mc = -2 pi rho b z_dot^2 along the motion adds to the lift a force L tan(a): the
    # resultant is the flat plate's normal force, along the section's w_z; aero.drag: false leaves the lift
    case = _case(tmp_path, CASE.replace("  chord: 1.0\n", f"  chord: 1.0\n  drag: {str(drag).lower()}\n"))
    system, _, _ = solvers.build_system(case)
    ev = system.evaluate(np.zeros(system.nq), np.zeros(system.nq), np.zeros(system.nu), Pose(), 0.0,
                         with_mass=False, dynamic=False)
    F = ev.aero.strip_forces
    wind = np.array([0.0, -1.0, 0.0])  # the air along -B_y
    along_wind = F @ wind
    if drag:
        np.testing.assert_allclose(np.einsum("ki,ki->k", F, ev.aero.w_y), 0.0, atol=1e-12 * np.abs(F).max())
        np.testing.assert_allclose(along_wind, ev.aero.lift * np.tan(ALPHA), rtol=1e-12)
    else:
        np.testing.assert_allclose(along_wind, 0.0, atol=1e-12 * np.abs(F).max())
