"""Thin-airfoil strip loads (paper Sec. II.E, Eq. 13 and 15; Peters & Johnson 1994;
trailing-edge flap terms from Theodorsen 1935, NACA Report 496).

Sign conventions (paper nomenclature and Fig. 2, Eq. 13):
* ydot, zdot: translational velocity of the reference-axis point of the airfoil
  relative to the air, resolved in the a0 frame (a0y along the zero-lift line
  toward the leading edge, a0z normal, "up").  In forward flight ydot > 0 and the
  angle of attack is -zdot/ydot.  Subtract the gust velocity (resolved in a0)
  from the inertial velocity before calling.
* alpha: pitch, nose (leading edge) up positive; alphadot, alphaddot its rates.
* zddot: inertial acceleration of the reference-axis point resolved on a0z, NOT
  the time derivative of the a0z component zdot.  The two differ by the frame
  rate: zddot = d(zdot)/dt + alphadot*ydot.  Only this reading reduces Eq. 13 to
  Theodorsen's noncirculatory lift pi rho b^2 (hddot + U alphadot - b a alphaddot)
  (tests/core/aero/test_aero_airfoil.py checks it).
* d: distance of the midchord in FRONT of the reference axis (Theodorsen's b*a
  with a the axis position aft of midchord in semichords).
* l: lift, m: moment nose-up positive, d_mc: drag-direction force.  Eq. 13
  gives d_mc = -2 pi rho b (zdot + d alphadot + lam0)^2 <= 0; Eq. 16 applies
  {0, d, l} and {m, 0, 0} in the a1 frame (a1y along the motion velocity), so
  d_mc opposes the motion.  Its magnitude equals the flat-plate leading-edge
  suction, but with the opposite sign to a suction force resolved in a0.
"""
from __future__ import annotations

import numpy as np
from numba import njit


def _num(x):
    # float arrays, but complex stays complex (frequency-domain use, e.g. tests vs Theodorsen)
    return np.asarray(x) + 0.0


def downwash(b, d, zdot, alphadot):
    """Normal-velocity term of the circulatory lift in Eq. 13, w = -zdot + (b/2 - d) alphadot.

    It is the downwash at the three-quarter-chord point (b/2 - d behind the
    reference axis); the Peters inflow (peters.py) is driven by its rate.
    """
    return -np.asarray(zdot) + (0.5 * np.asarray(b) - np.asarray(d)) * np.asarray(alphadot)


def downwash_rate(b, d, ydot, zddot, alphadot, alphaddot):
    """w_dot = -zddot + ydot alphadot + (b/2 - d) alphaddot (rigid strip, b and d constant).

    d(zdot)/dt of the rotating-frame component is zddot - alphadot*ydot (zddot is
    the acceleration component, see module docstring), hence the ydot*alphadot
    term; with it the Peters input equals Theodorsen's
    d/dt(hdot + U alpha + b(1/2 - a) alphadot) at small angles.  Add the rate of
    any gust or flap downwash (flap_downwash) separately.
    """
    return (-np.asarray(zddot) + np.asarray(ydot) * np.asarray(alphadot)
            + (0.5 * np.asarray(b) - np.asarray(d)) * np.asarray(alphaddot))


def midchord_loads(rho, b, d, ydot, zdot, alphadot, zddot, alphaddot, lam0):
    """Lift, moment and drag per unit span about the midchord, paper Eq. 13.

    The circulatory lift term 2 pi rho b ydot^2 [-zdot/ydot + (b/2-d) alphadot/ydot
    - lam0/ydot] is evaluated as 2 pi rho b ydot (-zdot + (b/2-d) alphadot - lam0),
    algebraically identical and finite at ydot = 0.  All arguments broadcast
    (complex amplitudes are accepted for linear frequency-domain use).
    """
    rho, b, d = (_num(x) for x in (rho, b, d))
    yd, zd, ad, zdd, add, l0 = (_num(x) for x in (ydot, zdot, alphadot, zddot, alphaddot, lam0))
    return _eq13(rho, b, d, yd, zd, ad, zdd, add, l0)


def _eq13(rho, b, d, yd, zd, ad, zdd, add, l0):
    # Eq. 13 in arithmetic only: the same source runs on numpy arrays here and compiled per strip
    # in the step (eq13 below), so there is one implementation of the loads
    prb2 = np.pi * rho * b * b
    l_mc = prb2 * (-zdd + yd * ad - d * add) + 2.0 * np.pi * rho * b * yd * (-zd + (0.5 * b - d) * ad - l0)
    m_mc = prb2 * (-0.125 * b * b * add - yd * zd - d * yd * ad - yd * l0)
    d_mc = -2.0 * np.pi * rho * b * (zd * zd + d * d * ad * ad + l0 * l0
                                     + 2.0 * d * zd * ad + 2.0 * zd * l0 + 2.0 * d * ad * l0)
    return l_mc, m_mc, d_mc


eq13 = njit(cache=True)(_eq13)


def to_reference_axis(l, m, dd, d):
    """Transfer midchord loads to the reference axis, paper Eq. 15: l_ra = l, m_ra = m + d l, d_ra = dd.

    The midchord lies d in front of the axis, so lift there adds d*l nose-up.
    """
    l = _num(l)
    return l, _num(m) + _num(d) * l, _num(dd)


def theodorsen_flap_coefficients(hinge_fraction):
    """Theodorsen's (NACA 496) geometric flap coefficients for a hinge at x_h/c from the LE.

    Theodorsen's hinge coordinate e (his "c") is the hinge position aft of the
    midchord in semichords, e = 2 x_h/c - 1.  With a = 0 (moments about midchord).
    Returns a dict with T1, T3, T4, T5, T7, T8, T10, T11, T12 and e.
    """
    xh = np.asarray(hinge_fraction, dtype=float)
    if np.any((xh < 0.0) | (xh > 1.0)):
        raise ValueError("hinge_fraction must lie in [0, 1]")
    e = 2.0 * xh - 1.0
    s = np.sqrt(np.clip(1.0 - e * e, 0.0, None))
    ac = np.arccos(np.clip(e, -1.0, 1.0))
    return dict(
        e=e,
        T1=-s * (2.0 + e * e) / 3.0 + e * ac,
        T3=-(0.125 + e * e) * ac * ac + 0.25 * e * s * ac * (7.0 + 2.0 * e * e) - 0.125 * (1.0 - e * e) * (5.0 * e * e + 4.0),
        T4=-ac + e * s,
        T5=-(1.0 - e * e) - ac * ac + 2.0 * e * s * ac,
        T7=-(0.125 + e * e) * ac + 0.125 * e * s * (7.0 + 2.0 * e * e),
        T8=-s * (2.0 * e * e + 1.0) / 3.0 + e * ac,
        T10=s + ac,
        T11=ac * (1.0 - 2.0 * e) + s * (2.0 - e),
        T12=s * (2.0 + e) - ac * (2.0 * e + 1.0),
    )


def flap_downwash(b, U, delta, delta_dot, hinge_fraction):
    """Flap contribution to the circulatory downwash w: (T10/pi) U delta + (b T11 / (2 pi)) delta_dot.

    Theodorsen's Q term.  To let the Peters inflow carry the circulatory lag of
    the flap, add this to w in Eq. 13 (lift and moment brackets) and its rate to
    w_dot, and use flap_loads(..., lift_deficiency=0) for the rest.
    """
    T = theodorsen_flap_coefficients(hinge_fraction)
    return T["T10"] / np.pi * np.asarray(U) * np.asarray(delta) + np.asarray(b) * T["T11"] / (2.0 * np.pi) * np.asarray(delta_dot)


def flap_loads(rho, b, U, delta, delta_dot, delta_ddot, hinge_fraction, lift_deficiency=1.0):
    """Lift and midchord-moment increments per unit span of a trailing-edge flap (Theodorsen 1935).

    delta: flap deflection relative to the airfoil, trailing edge DOWN positive
    (it raises lift); lift up, moment nose-up positive (same as Eq. 13).  With
    e = 2 x_h - 1 and Q_f = flap_downwash(...):

      dl  = -rho b^2 (U T4 delta_dot + b T1 delta_ddot) + 2 pi rho U b C Q_f
      dm  = -rho b^2 [(T4 + T10) U^2 delta + (T1 - T8 - e T4 + T11/2) U b delta_dot
                      - (T7 + e T1) b^2 delta_ddot] + pi rho U b^2 C Q_f

    (Theodorsen's P and M_alpha with a = 0, P = -dl.)  C = lift_deficiency:
    1 gives the quasi-steady increments; 0 leaves only the noncirculatory part,
    for use when the flap downwash is fed to the Peters inflow instead.
    Steady: dCl/ddelta = 2 T10 = 2 (acos e + sqrt(1 - e^2)), dCm_mc/ddelta = -T4/2.
    """
    T = theodorsen_flap_coefficients(hinge_fraction)
    rho, b, U = (_num(x) for x in (rho, b, U))
    dl_, dd_, ddd_ = (_num(x) for x in (delta, delta_dot, delta_ddot))
    return _flap(rho, b, U, dl_, dd_, ddd_, T["T1"], T["T4"], T["T7"], T["T8"], T["T10"], T["T11"], T["e"],
                 lift_deficiency)


def flap_coefficient_row(hinge_fraction) -> np.ndarray:
    """(T1, T4, T7, T8, T10, T11, e) of a hinge, in the order `flap_increments` takes them."""
    T = theodorsen_flap_coefficients(hinge_fraction)
    return np.array([T[k] for k in ("T1", "T4", "T7", "T8", "T10", "T11", "e")], dtype=float)


def _flap(rho, b, U, delta, delta_dot, delta_ddot, T1, T4, T7, T8, T10, T11, e, C):
    # Theodorsen's flap terms in arithmetic only (one source for numpy and the compiled step)
    Q = T10 / np.pi * U * delta + b * T11 / (2.0 * np.pi) * delta_dot
    dl = -rho * b * b * (U * T4 * delta_dot + b * T1 * delta_ddot) + 2.0 * np.pi * rho * U * b * C * Q
    dm = (-rho * b * b * ((T4 + T10) * U * U * delta + (T1 - T8 - e * T4 + 0.5 * T11) * U * b * delta_dot
                          - (T7 + e * T1) * b * b * delta_ddot)
          + np.pi * rho * U * b * b * C * Q)
    return dl, dm


flap_increments = njit(cache=True)(_flap)
