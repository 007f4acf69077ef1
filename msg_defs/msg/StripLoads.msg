# Coupling protocol, aero node -> solver: aerodynamic loads per unit span of
# every strip for one StripMotion (Eq. 13-16 of Su & Cesnik, apparent mass and
# inflow included), resolved in the body frame with REP-103 axes.
#
# header.stamp: sim time of the motion answered.

std_msgs/Header header

# The request's sequence and step.
uint64 sequence
uint64 step

# False when the request could not be answered (then `error` says why and the
# solver stops with that error).
bool ok
string error

# Force (N/m) and moment about the reference axis (N m/m) per unit span,
# 3 per strip.
float64[] force
float64[] moment
