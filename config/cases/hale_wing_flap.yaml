# Example for controller-in-the-loop testing: the HALE wing of Patil, Hodges & Cesnik (2001)
# (paper Tables 5-10) with an outboard flap.  SI units, rad.
name: hale_wing_flap
description: >-
  Controller-in-the-loop example (our case, not the paper's): hale_wing_aero with an
  outboard trailing-edge flap (last 4 m of span, 25 % chord) for strain-gauge feedback.
  Same wing, speed, gravity off; the 25 m/s LCO of the paper develops open loop.

structure:
  boundary: clamped
  damping: 0.0                      # not given in the paper
  gravity: [0.0, 0.0, 0.0]          # paper III.C: results "without gravity effects"
  sections:
    wing:
      stiffness:
        extension: 1.0e8            # not given in the paper: effectively inextensible
        torsion: 1.0e4              # Table 5
        flat_bending: 2.0e4         # Table 5
        edge_bending: 4.0e6         # Table 5
      mass: 0.75                    # Table 5, kg/m
      cg: [0.0, 0.0]                # Table 5: c.g. at 50 % chord, on the reference axis
      inertia:
        torsion: 0.1                # Table 5: rotational moment of inertia, kg m
        flat_bending: 0.0           # not given; 0 reproduces Table 6
        edge_bending: 0.0           # not given; 0 reproduces Table 6
  members:
    - name: wing
      length: 16.0                  # Table 5
      section: wing
      elements: 20                  # paper: 20 elements
      root:
        pitch: 0.03490658503988659  # 2 deg root pitch (paper III.D)

aero:
  speed: 25.0                       # paper III.D-E, m/s
  altitude: 20000.0                 # paper III.C: 20 km (ISA density 0.0889 kg/m^3)
  chord: 1.0                        # Table 5
  reference_axis: 0.5               # Table 5: beam reference axis at 50 % chord
  inflow_states: 6                  # paper III.E: 6 inflow states per strip
  control_surfaces:
    - name: flap                    # our choice: outboard 25 % of span, 25 % chord
      s_start: 12.0
      s_end: tip
      hinge: 0.75
      min_deflection: -0.2
      max_deflection: 0.2

transient:
  duration: 100.0                   # paper III.E: 100 s of LCO
  dt: 0.01                          # our choice
  rho_inf: 0.9
  initial: static                   # paper III.E: start from the static aeroelastic state
  perturbation: 0.01                # our choice: 1 cm/s tip velocity seeds the flutter instability

static:
  load_steps: 4

sensors:
  # virtual strain gauges (our choice): root flat bending on the upper surface, and a
  # +45 deg torsion gauge; 1 kHz-class electronics modelled at the 100 Hz step rate
  strain_gauges:
    - name: root_bending
      s: 0.4                         # middle of the first element, m
      z: 0.01                        # 1 cm above the reference axis (upper skin), m
      direction: axial
      noise_sigma: 1.0e-6
      seed: 1
    - name: root_torsion
      s: 0.4
      y: 0.25
      direction: "+45"
      noise_sigma: 1.0e-6
      seed: 2
