# The conventional HALE aircraft of Patil, Hodges & Cesnik, "Nonlinear Aeroelasticity and Flight
# Dynamics of High-Altitude Long-Endurance Aircraft", J. Aircraft 38(1), 2001: the seed paper's HALE
# wing (Su & Cesnik Table 5) as both halves of a 32 m wing, a 10 m tail boom, a horizontal and a
# vertical tail at its end, a 50 kg payload at the wing root; free flight at 20 km.  SI units, rad.
# `strainbeam trim hale_aircraft` trims it for steady level flight (docs/trim.md).
name: hale_aircraft
description: >-
  Patil, Hodges & Cesnik (2001) conventional HALE: 32 m wing of the HALE wing section (Table 5),
  10 m stiff tail boom, 5 m x 0.5 m horizontal tail with a full-span 25 % elevator, 2.5 m x 0.5 m
  vertical tail with a full-span 25 % rudder, 25 % ailerons on the outer 4 m of each wing half, 50 kg payload at the wing root, an engine at the wing root; 20 km, free flight,
  gravity on.

structure:
  boundary: free
  damping: 0.0                      # not given in the paper
  gravity: [0.0, 0.0, -9.80665]     # level flight is trimmed against gravity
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
        torsion: 0.1                # Table 5, kg m
        flat_bending: 0.0           # not given; 0 as in hale_wing_aero (reproduces Table 6)
        edge_bending: 0.0
    tail:
      # Patil et al. treat the boom and the tails as rigid; ours are 1e4 times the wing's bending
      # stiffness (a 10 m boom under its tail's few newtons bends by micrometres) and light:
      # 0.08 kg/m (our choice, the value AeroBeams.jl's model of this aircraft uses: 1.4 kg of tail
      # against 74 kg of aircraft)
      stiffness:
        extension: 1.0e9
        torsion: 1.0e8
        flat_bending: 1.0e8
        edge_bending: 1.0e8
      mass: 0.08
      inertia:
        torsion: 1.0e-4             # our choice: a thin tube; the tail's rotary inertia does not enter trim
        flat_bending: 5.0e-5
        edge_bending: 5.0e-5
  members:
    - name: wing_right              # along +B_x, leading edge forward (w_y = B_y)
      length: 16.0                  # Table 5: 16 m half span, 32 m span
      section: wing
      elements: 16                  # our choice: 1 m elements (the seed paper's half wing has 20);
                                    #   the trim's Jacobian has a column per strain
    - name: wing_left               # along -B_x: rolled by pi about B_y, so w_y stays forward (into the
      length: 16.0                  #   wind) and w_z points down: a symmetric section flies upside down
      section: wing                 #   the same (the trim gives its flaps the mirrored deflection)
      elements: 16
      root:
        dihedral: 3.141592653589793
    - name: boom                    # 10 m aft from the wing root (w_x = -B_y, w_y = B_x, w_z = B_z)
      length: 10.0
      section: tail
      elements: 5                   # stiff: a few elements carry its mass and the tail's loads
      root:
        sweep: 1.5707963267948966
    - name: htail_right             # horizontal tail at the boom's end, right half: w_x = B_x, w_y = B_y
      length: 2.5
      section: tail
      elements: 5
      root:
        member: boom
        s: tip
        orientation: {euler: [1.5707963267948966, 0.0, 0.0]}
    - name: htail_left              # left half: w_x = -B_x, w_y = B_y, w_z = -B_z (as wing_left)
      length: 2.5
      section: tail
      elements: 5
      root:
        member: boom
        s: tip
        orientation: {euler: [-1.5707963267948966, 0.0, 3.141592653589793]}
    - name: vtail                   # vertical tail at the boom's end: w_x = B_z, w_y = B_y, w_z = -B_x
      length: 2.5
      section: tail
      elements: 5
      root:
        member: boom
        s: tip
        orientation: {euler: [1.5707963267948966, -1.5707963267948966, 0.0]}
  point_masses:
    - name: payload                 # 50 kg at the wing root, on the reference axis (the paper's payload)
      member: wing_right
      s: 0.0
      mass: 50.0
      inertia: [200.0, 200.0, 200.0]  # our choice (not in the paper; no effect on trim): a pod of ~2 m,
                                      #   as AeroBeams.jl's model of this aircraft takes it

loads:
  thrust:
    - name: engine                  # at the wing root along the flight direction (w_y of wing_right = B_y)
      member: wing_right
      s: 0.0
      direction: [0.0, 1.0, 0.0]
      thrust: 0.0                   # `strainbeam trim` finds the level-flight thrust
      max_thrust: 200.0             # our choice; a few times the trimmed drag
      max_rate: 100.0

aero:
  speed: 25.0                       # m/s, the paper's reference trim speed
  altitude: 20000.0                 # the paper: 20 km (ISA density 0.0889 kg/m^3)
  chord: 1.0                        # Table 5: the wing's chord
  reference_axis: 0.5               # Table 5: beam reference axis at 50 % chord
  members: [wing_right, wing_left, htail_right, htail_left, vtail]   # the boom carries no lift
  planform:
    - {member: htail_right, chord: 0.5}   # the paper: 0.5 m tail chord
    - {member: htail_left, chord: 0.5}
    - {member: vtail, chord: 0.5}
  inflow_states: 6                  # as the seed paper's wing
  control_surfaces:
    # full-span 25 % elevator (hinge at 75 % chord) on both halves of the horizontal tail; the trim
    # and `inputs` deflect them together (trailing edge down positive in each half's own w frame)
    - {name: elevator_right, member: htail_right, hinge: 0.75}
    - {name: elevator_left, member: htail_left, hinge: 0.75}
    # our choice (the paper fixes no roll or yaw controls): 25 % chord ailerons on the outer quarter of each
    # wing half (12 m to the tip, the four outer 1 m strips) and a full-span 25 % rudder on the vertical tail
    - {name: aileron_right, member: wing_right, s_start: 12.0, hinge: 0.75}
    - {name: aileron_left, member: wing_left, s_start: 12.0, hinge: 0.75}
    - {name: rudder, member: vtail, hinge: 0.75}   # + : trailing edge toward +B_x (vtail's w_z = -B_x), so the
                                                   #   tail's side force is along -B_x and the nose yaws right
  controls:
    # what control_surfaces/command names: gains are trailing edge down in B (the left halves are rolled by pi,
    # so their own deflections take the opposite sign; docs/case_schema.md).  The trim deflects the elevator_*
    # surfaces together, as `elevator` does: its trim value is `strainbeam trim`'s elevator.
    - name: elevator                # + : both halves trailing edge down (nose down)
      surfaces: [{surface: elevator_right, gain: 1.0}, {surface: elevator_left, gain: 1.0}]
    - name: aileron                 # + : right trailing edge down, left up: the right wing rises (roll left,
      surfaces: [{surface: aileron_right, gain: 1.0}, {surface: aileron_left, gain: -1.0}]   # negative about B_y)

transient:
  duration: 1.0
  dt: 0.01                          # our choice
  rho_inf: 0.9
  initial: rest

outputs:
  tip_member: wing_right
