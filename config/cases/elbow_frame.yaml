# Elbow frame: Simo & Vu-Quoc, "On the dynamics in space of rods undergoing large motions -
# a geometrically exact approach", CMAME 66 (1988), the right-angle frame example; the same
# data as AeroBeams.jl's elbowFrame test (test/examples/elbowFrame.jl), whose digitized
# histories of the published out-of-plane elbow and tip displacements
# (test/referenceData/elbowFrame/u3_elbow.txt, u3_tip.txt) tests/core/test_elbow_frame.py
# compares against.  SI units, rad.
#
# The strain-based beam has no shear strains: GA = 1e6 of the reference is taken as rigid
# (EA = GA, so shear is as stiff as extension; its effect on a 10 m leg with EI = 1e3 is
# ~ EI/(GA L^2) = 1e-5).
name: elbow_frame
description: >-
  Two 10 m legs at 90 degrees in the B_x-B_y plane, clamped at the first leg's root; an
  out-of-plane (B_z) dead force at the elbow ramped 0 -> 50 N over 1 s and back to 0 at 2 s,
  then free vibration to 30 s.

structure:
  boundary: clamped
  sections:
    rod:
      stiffness:
        extension: 1.0e6            # EA
        torsion: 1.0e3              # GJ
        flat_bending: 1.0e3         # EI
        edge_bending: 1.0e3         # EI
      mass: 1.0                     # rho A, kg/m
      inertia:
        torsion: 20.0               # 2 rho I (polar), kg m
        flat_bending: 10.0          # rho I
        edge_bending: 10.0          # rho I
  members:
    - name: leg1
      length: 10.0
      section: rod
      elements: 20                  # the reference's mesh (converged: 10 per leg moves the extremes < 0.5 %)
    - name: leg2
      length: 10.0
      section: rod
      elements: 20
      root:
        member: leg1                # hung from the first leg's tip: the elbow
        s: tip
        orientation:
          euler: [1.5707963267948966, 0.0, 0.0]   # yaw 90 deg about leg1's w_z: leg2 along B_y

loads:
  points:
    - name: elbow
      member: leg1
      s: tip
      force: [0.0, 0.0, 50.0]       # dead, B_z: F(t) = 50 N x the hat function below
      time: {kind: hat, duration: 1.0}

transient:
  duration: 30.0
  dt: 0.05                          # the reference's time step
  rho_inf: 0.9                      # our choice: light numerical dissipation of the unresolved axial modes

outputs:
  tip_member: leg2
