"""A fast flutter check against a published value: the Goland wing (Goland 1945; properties as
tabulated by Patil, Hodges & Cesnik 2001), a uniform cantilever with the elastic axis at 33 %
chord and the c.g. at 43 %, at sea-level density.  Flutter: 137 m/s at 70.7 rad/s (Goland's
solution; strip-theory beam codes get 136-137 m/s, 69-70 rad/s).  Ours: 136.8 m/s, 68.4 rad/s
(8 elements, 6 Peters states).

The sweep is three speeds with the crossing near the low end of the last interval (Re s -0.20 at
136 m/s, +3.38 at 150 m/s): interpolated from the stable end the crossing lands at 136.8 m/s,
from the wrong end at 149 m/s.  The HALE wing's flutter tests are slow; this one takes about 1 s.

Divergence of the same wing against the closed form of a uniform straight cantilever in steady strip
theory (pure torsion: bending does not change an unswept wing's incidence): GJ theta'' + q c e a0 theta
= 0, theta(0) = theta'(L) = 0, so q_D = pi^2 GJ / (4 L^2 c e a0) with e = 0.08 c from the quarter chord
to the axis and a0 = 2 pi: 276.5 m/s (ours 276.7; incompressible, as the model is)."""
import numpy as np
import pytest

from strainbeam_ros.config import load_case
from strainbeam_ros.core import flutter

GOLAND = """\
name: goland_wing
description: Goland wing (Goland 1945), clamped, strip theory with Peters inflow
structure:
  boundary: clamped
  sections:
    wing:
      stiffness: {extension: 1.0e10, torsion: 0.987e6, flat_bending: 9.77e6, edge_bending: 9.77e8}
      mass: 35.71                    # kg/m
      cg: [-0.18288, 0.0]            # 43 % chord: 0.1 c behind the 33 % axis (w_y points forward)
      inertia: {torsion: 8.64, flat_bending: 0.0, edge_bending: 0.0}   # kg m, about the c.g.
  members:
    - name: wing
      length: 6.096                  # 20 ft
      section: wing
      elements: 8
aero:
  speed: 137.0
  density: 1.02
  chord: 1.8288                      # 6 ft
  reference_axis: 0.33
  inflow_states: 6
"""
U_F, OMEGA_F = 137.0, 70.7  # m/s, rad/s


@pytest.fixture(scope="module")
def goland(tmp_path_factory):
    path = tmp_path_factory.mktemp("goland") / "goland_wing.yaml"
    path.write_text(GOLAND)
    return load_case(path)


def test_goland_wing_flutters_at_the_published_speed_and_frequency(goland):
    res = flutter.sweep(goland, [120.0, 136.0, 150.0])
    assert res.flutter_speed is not None
    assert res.flutter_speed == pytest.approx(U_F, rel=0.01)  # ours 136.8
    assert 2 * np.pi * res.flutter_frequency_hz == pytest.approx(OMEGA_F, rel=0.04)  # ours 68.4
    assert res.divergence_speed is None  # no real root crosses in the sweep
    # stable below, one unstable oscillatory root above, about 11 Hz
    s_lo, s_hi = res.sweep[0].eigenvalues, res.sweep[-1].eigenvalues
    band = lambda s: s[(np.abs(s) < 2 * np.pi * 50) & (np.abs(s.imag) > 1e-3)]
    assert band(s_lo).real.max() < 0
    up = band(s_hi)[band(s_hi).real > 1e-6]
    assert len(up[up.imag > 0]) == 1 and 60 < up[up.imag > 0][0].imag < 72


def test_goland_wing_diverges_at_the_closed_form_torsional_divergence_speed(goland):
    GJ, L, c, rho = 0.987e6, 6.096, 1.8288, 1.02
    q_D = np.pi**2 * GJ / (4 * L**2 * c * (0.08 * c) * 2 * np.pi)
    U_D = np.sqrt(2 * q_D / rho)  # 276.5 m/s
    res = flutter.sweep(goland, [250.0, 270.0, 300.0])  # Re s of the real root: -4.7, -1.4, +4.8
    assert res.divergence_speed == pytest.approx(U_D, rel=0.005)  # at 300 m/s if not interpolated
