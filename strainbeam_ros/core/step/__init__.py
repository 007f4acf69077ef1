"""One time step of the strain-based beam, compiled (numba, ``cache=True``), as its stages in order.

    s0_layout      the case laid out once in flat arrays: elements as a tree, nodes, stations, half-element
                   segments (mass and load integration)
    s1_kinematics  strains -> frames, Jacobian twists, velocities, J_dot eps_dot        (Eq. 4-6, 9)
    s2_loads       inertial (constant mass on h), gravity, elastic, point / distributed /
                   commanded loads as wrenches, J^T of them                             (Eq. 8, 12)
    s3_aero        strip motion, thin-airfoil loads, flaps, gusts, Peters inflow         (Eq. 13-16, 14)
    s4_residual    r(x) = M x + f projected on the FEM or modal coordinates, the
                   iteration matrix                                                     (Eq. 10, 17, 21-23)
    s5_newton      generalized-alpha predictor, Newton sub-iterations, update           (Chung-Hulbert)

Data flows forward in flat arrays (Layout -> Work -> Strips); each stage's functions say
"Update <outputs> given <inputs>".  Python enters once per step (integrators.generalized_alpha.step)
or once per evaluation (system.BeamSystem.evaluate, for statics, modes and the partitioned coupling),
and both run the same stages: there is one implementation of the physics.  `warmup` compiles (or loads
from the cache) every kernel a run can need.
"""
