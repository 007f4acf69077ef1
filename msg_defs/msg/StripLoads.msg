# Coupling protocol, aero node -> solver: aerodynamic loads per unit span of
# every strip for one StripMotion (or, answering a COMMIT with predict, for
# the extrapolated motion of the next step) (Eq. 13-16 of Su & Cesnik, apparent mass and
# inflow included), resolved in the body frame with REP-103 axes.
#
# header.stamp: sim time of the motion answered.

std_msgs/Header header

# The request's sequence; the step the loads are for (a predicted answer: the
# committed step + 1) and its sim time, s.
uint64 sequence
uint64 step
float64 time

# False when the request could not be answered (then `error` says why and the
# solver stops with that error).
bool ok
string error

# Force (N/m) and moment about the reference axis (N m/m) per unit span,
# 3 per strip.
float64[] force
float64[] moment

# LINEARIZE and predicted answers: d(force, moment)/d(motion) per strip at the
# motion `linearization_point`, the exact inflow response of the step included;
# 6 x 24 per strip, row-major: rows force x, y, z, moment x, y, z; columns the
# StripMotion fields of one strip in order rotation (9, row-major), position,
# velocity, acceleration, angular_velocity, angular_acceleration (3 each).
# Same axes and units as the fields. Empty otherwise.
float64[] jacobian

# The motion the loads and jacobian are evaluated at, 24 per strip in the
# jacobian's column order (empty when there is no jacobian).
float64[] linearization_point

# Of the last committed step: max over strips of |exact - linearized| loads at
# the accepted motion over the largest exact load (NaN: not known).
float64 linearization_error
