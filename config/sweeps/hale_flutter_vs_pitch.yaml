# Nonlinear flutter of the HALE wing (Patil, Hodges & Cesnik 2001; Su & Cesnik III.D) against the root
# pitch: at each pitch the roots of structure + inflow linearized about the static aeroelastic state at
# every speed (`strainbeam flutter --about deformed`).  The paper's nonlinear flutter at 2 deg
# (23.3 m/s, 1.61 Hz) is the 2 deg point; 0 deg is the linear flutter (32.2 m/s, 3.60 Hz).
name: hale_flutter_vs_pitch
description: HALE wing nonlinear flutter speed and frequency versus root pitch, 0-5 deg
case: hale_wing_aero
run:
  kind: flutter
  about: deformed
  speeds: {start: 14.0, stop: 36.0, num: 23}   # 1 m/s steps; the crossing is interpolated
parameters:
  - key: structure.members.0.root.pitch
    units: deg
    range: {start: 0.0, stop: 5.0, num: 6}
