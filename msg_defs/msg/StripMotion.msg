# Coupling protocol, solver -> aero node: the aerodynamic strips' motion at one
# Newton sub-iterate of a solver step (docs/ros_service.md, the coupling
# scheme). Answered by one StripLoads with the same sequence number (COMMIT:
# only when `predict` is set).
#
# Conventions: SI units (m, rad, s); vectors and frames in the body frame
# "<prefix>body" with REP-103 axes (x forward, y left, z up), per strip in
# strip order (one strip per element of each lifting member, root to tip).
# header.stamp: sim time of the motion; header.frame_id: the body frame.

std_msgs/Header header

uint8 KIND_STATIC=0
uint8 KIND_INITIAL=1
uint8 KIND_STEP=2
uint8 KIND_COMMIT=3
uint8 KIND_LINEARIZE=4
# STATIC: steady loads (inflow zero, no state change). INITIAL: the state at
# `step` (resets the inflow to zero). STEP: a trial of step `step` from the
# state at step - 1 (the first trial of a step commits the previous step's
# last). LINEARIZE: a trial like STEP, answered with the loads and their
# derivatives with respect to this motion (StripLoads.jacobian). COMMIT: step
# `step` is accepted (sent after every step); with the strip arrays filled it
# carries the accepted motion and the aero node advances the inflow exactly
# there, with them empty the last answered trial is final; the aero node then
# publishes aero/state for that step.
uint8 kind

# COMMIT with motion only: answer it with the linearization for step + 1 about
# a motion extrapolated from the last accepted ones (empty jacobian until three
# consecutive steps are known).
bool predict

# Request number, echoed by the reply.
uint64 sequence

# Solver step the motion belongs to.
uint64 step

# Sim time of the motion, s (the solver's double; the stamp is its ns rounding).
float64 time

# Step size, s (STEP only).
float64 dt

# Strip section frame: 9 per strip, row-major 3x3 whose columns are the
# section axes w_x (along the reference line), w_y (toward the leading edge),
# w_z (normal), in body axes.
float64[] rotation

# Reference-axis point (m), its velocity (m/s) and acceleration (m/s^2), the
# section's angular velocity (rad/s) and angular acceleration (rad/s^2):
# 3 per strip each, body axes, inertial rates of the body-relative motion.
float64[] position
float64[] velocity
float64[] acceleration
float64[] angular_velocity
float64[] angular_acceleration

# Attitude of the body frame: row-major rotation world -> body (REP-103 axes).
float64[9] body_attitude

# Control-surface deflections (rad) and rates (rad/s) in force for this step.
string[] surface_names
float64[] deflections
float64[] deflection_rates
