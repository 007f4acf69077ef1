# Monte-Carlo gust loads of the HALE wing below its flutter speed (23.4 m/s at 2 deg root pitch): 22 m/s,
# Dryden vertical turbulence (MIL-HDBK-1797 form, 0.5 m/s rms, L_w = 533.4 m) from 64 seeded records, each
# 20 s from the static aeroelastic state.  Reports the root-bending gauge's strain peak per record
# (and its peak increment over the static strain); `strainbeam plot` draws their exceedance curves.
name: hale_gust_campaign
description: HALE wing at 22 m/s in Dryden turbulence, 64 seeds, root-bending strain peaks
case: hale_wing_aero
set:
  - aero.speed=22.0
  - aero.turbulence.sigma=0.5
  - transient.perturbation=0.0        # below flutter the static state needs no seed
run:
  kind: simulate
  duration: 20.0
  aero: embedded
  outputs: [tip, gauges]
parameters:
  - key: aero.turbulence.seed
    random: {seed: 2026, count: 64, integers: [0, 1000000]}
