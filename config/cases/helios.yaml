# The Helios-like flying wing of Patil & Hodges, "Flight Dynamics of Highly Flexible Flying Wings",
# J. Aircraft 43(6), 2006 (doi:10.2514/1.17640): six 40 ft wing sections of 8 ft chord, the outer two
# at 10 deg dihedral (72.8 m projected span), pods hanging below the wing, propellers along the span;
# sea level, 40 ft/s.  SI units, rad.  The paper's property table is taken as AeroBeams.jl's model of
# it gives it (`create_Helios` in src/..., github.com/luizpancini/AeroBeams.jl; its example
# test/examples/heliosTrim.jl compares with the paper's trim curves).  `strainbeam trim helios` trims
# it for steady level flight (docs/trim.md, "The Helios flying wing").
name: helios
description: >-
  Patil & Hodges (2006) Helios-like flying wing: 4 x 40 ft straight centre wing and two 40 ft outer
  sections at 10 deg dihedral, 8 ft chord, spar at 25 % chord, full-span 25 % trailing-edge flaps as
  elevators, a 60 lb centre pod carrying the payload and two 50 lb pods at the dihedral breaks, 3 ft
  below the wing, five engine stations sharing the thrust; sea level, 12.19 m/s, free flight, gravity.

structure:
  boundary: free
  damping: 0.0                      # not given in the paper
  gravity: [0.0, 0.0, -9.80665]
  sections:
    wing:
      stiffness:
        extension: 1.0e8            # the paper: inextensible (AeroBeams.jl: 1e12); ours 1e8 as the HALE's
                                    #   (axial strain below 1e-6 at trim; the trim's Jacobian is by differences)
        torsion: 1.6530e5           # GJ, N m^2 (the paper's 0.4e6 lb ft^2)
        flat_bending: 1.0331e6      # EI flat, N m^2 (2.5e6 lb ft^2)
        edge_bending: 1.2398e7      # EI edge, N m^2 (30e6 lb ft^2)
      mass: 8.929                   # kg/m (6 lb/ft)
      cg: [0.0, 0.0]                # the paper: c.g. on the spar (25 % chord)
      inertia:
        torsion: 4.147              # kg m: the sum of the two below (a thin section's polar inertia)
        flat_bending: 0.691         # kg m (AeroBeams.jl rho*Iy)
        edge_bending: 3.456         # kg m (AeroBeams.jl rho*Iz)
  members:
    # Our choice of mesh, AeroBeams.jl's: 2.44 m elements (10 on each straight half, 5 on each outer
    # section).  The engine station at 40 ft is a node (element ends at 2.44 m).  `--set
    # structure.elements=4` gives a coarse aircraft for tests (6.1 m / 3.05 m elements; 40 ft still a node).
    - name: wing_right              # straight right half, 80 ft along +B_x, leading edge forward
      length: 24.384
      section: wing
      elements: 10
    - name: wing_right_outer        # the right outer section, 40 ft at 10 deg dihedral: Ry(-10 deg) in
      length: 12.192                #   wing_right's tip frame tilts w_x up toward w_z
      section: wing
      elements: 5
      root:
        member: wing_right
        s: tip
        orientation: {euler: [0.0, -0.17453292519943295, 0.0]}
    - name: wing_left               # straight left half: rolled by pi about B_y (w_x = -B_x, w_y = B_y,
      length: 24.384                #   w_z = -B_z; the trim gives its flaps the mirrored deflection)
      section: wing
      elements: 10
      root:
        dihedral: 3.141592653589793
    - name: wing_left_outer         # the left outer section: its parent's w_z points down, so +10 deg
      length: 12.192                #   about w_y raises it
      section: wing
      elements: 5
      root:
        member: wing_left
        s: tip
        orientation: {euler: [0.0, 0.17453292519943295, 0.0]}
  point_masses:
    # The pods as AeroBeams.jl's model has them: three point masses 3 ft (half the 6 ft pod length)
    # below the spar, the 60 lb centre pod carrying the payload and two 50 lb pods at the dihedral
    # breaks (the model whose trim curves match the paper's, AeroBeams.jl's, has these three; the
    # real Helios has five).  The pods' aerodynamics (vertical surfaces, no lift in symmetric flight,
    # 2 % drag in AeroBeams.jl) is left out: they are masses only.
    - name: payload                 # index 0, so `--set structure.point_masses.0.mass=M` sets the payload;
      member: wing_right            #   the paper's trim curves run from 0 to 500 lb (226.8 kg).
      s: 0.0                        #   Our choice of default: 250 lb (113.4 kg), mid range
      mass: 113.398
      offset: [0.0, 0.0, -0.9144]
    - name: pod_centre              # 60 lb
      member: wing_right
      s: 0.0
      mass: 27.216
      offset: [0.0, 0.0, -0.9144]
      inertia: [2.0, 0.5, 2.0]      # our choice (not in the paper; no effect on trim): a 6 ft pod
    - name: pod_right               # 50 lb at the right dihedral break
      member: wing_right
      s: tip
      mass: 22.680
      offset: [0.0, 0.0, -0.9144]
      inertia: [2.0, 0.5, 2.0]
    - name: pod_left                # 50 lb at the left break; the left half's w_z points down, so +0.9144
      member: wing_left
      s: tip
      mass: 22.680
      offset: [0.0, 0.0, 0.9144]
      inertia: [2.0, 0.5, 2.0]

loads:
  # Helios has 14 propellers; the paper's model (and AeroBeams.jl's) lumps them into five thrust
  # stations sharing the thrust equally: the centre and 40 ft and 80 ft out on each side, on the spar
  # along the flight direction (w_y = B_y on every straight half).  The trim shares its total among them.
  thrust:
    - {name: engine_centre, member: wing_right, s: 0.0, thrust: 0.0, max_thrust: 500.0, max_rate: 200.0}
    - {name: engine_right_in, member: wing_right, s: 12.192, thrust: 0.0, max_thrust: 500.0, max_rate: 200.0}
    - {name: engine_right_out, member: wing_right, s: tip, thrust: 0.0, max_thrust: 500.0, max_rate: 200.0}
    - {name: engine_left_in, member: wing_left, s: 12.192, thrust: 0.0, max_thrust: 500.0, max_rate: 200.0}
    - {name: engine_left_out, member: wing_left, s: tip, thrust: 0.0, max_thrust: 500.0, max_rate: 200.0}
    # max_thrust: our choice, a few times the trimmed drag per station

aero:
  # The paper's airfoil (AeroBeams.jl's HeliosWingAirfoil): c_l_alpha = 2 pi, c_d0 = 0.01, c_m0 = 0.025,
  # flap c_l_delta = 1.0 and c_m_delta = -0.25 per rad.  Our strips are Eq. 13's thin flat plate (2 pi,
  # no c_d0, no c_m0) with Theodorsen's flap (c_l_delta = 3.83 / rad at the 75 % hinge); the schema has
  # no key for c_m0, c_d0 or a flap table.  The consequences for trim are in docs/trim.md ("The Helios
  # flying wing"): the paper trims its c_m0 with ~6 deg of flap whose lift unloads the angle of attack.
  speed: 12.192                     # m/s: the paper's 40 ft/s
  altitude: 0.0                     # sea level (ISA 1.225 kg/m^3)
  chord: 2.4384                     # 8 ft
  reference_axis: 0.25              # the spar at 25 % chord
  members: [wing_right, wing_right_outer, wing_left, wing_left_outer]
  inflow_states: 6
  control_surfaces:
    # The paper's elevator: a full-span trailing-edge flap, the flap line at 75 % chord, all four
    # sections deflected together (AeroBeams.jl links them).  Named elevator* so the trim uses them;
    # delta_e > 0 is trailing edge down on every section.
    - {name: elevator_right, member: wing_right, hinge: 0.75}
    - {name: elevator_right_outer, member: wing_right_outer, hinge: 0.75}
    - {name: elevator_left, member: wing_left, hinge: 0.75}
    - {name: elevator_left_outer, member: wing_left_outer, hinge: 0.75}

transient:
  duration: 1.0
  dt: 0.01                          # our choice
  rho_inf: 0.9
  initial: rest

outputs:
  tip_member: wing_right_outer
