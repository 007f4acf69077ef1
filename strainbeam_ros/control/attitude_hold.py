"""Pitch-attitude hold: the elevator from the body's pitch and pitch rate, about a trim.

    delta_e = delta_e* + k_theta (theta - theta*) + k_q q,   |delta_e - delta_e*| <= limit

* theta: the body's pitch, nose up positive, rad: the elevation of the flight axis B_y above G's
  horizontal plane (in level flight, core.trim, the rotation about B_x = G_x: docs/trim.md);
* q: the pitch rate omega_B,x, nose up positive, rad/s (B_x along the right wing);
* delta_e: the elevator, trailing edge down positive on both tail halves (core.trim's elevator; on
  hale_aircraft the control `elevator`), so a positive delta_e pitches the nose down and positive gains
  oppose a nose-up excursion and a nose-up rate.
* theta*, delta_e*: the trim's pitch and elevator (core.trim.TrimResult.pitch, .elevator).

The paper's frames: B_x right wing, B_y forward, B_z up.  body/odom carries REP-103 axes (x forward, y
left, z up: ros/frames.py); there the pitch angle and rate are the negatives of these (positive about
y left is nose down): ros/messages.body_state_from_odometry returns the state in the paper's axes, and
`pitch` takes it from there.

The gains come from the linearization of the free aircraft about its trim (core.flight_dynamics,
y_dot = A y + B c): closing the loop on the elevator column b, A_cl = A + b (k_theta e_theta + k_q e_q)^T,
`design` picks from a grid of gains the pair whose least damped longitudinal flight root (phugoid, short
period and the other roots flight_dynamics.roots labels longitudinal and rigid-body, between its zero-root
threshold and BAND rad/s) is damped best, with every root below BAND stable; of equal ones the smaller
gains.  Attitude feedback is what stabilizes the flexible HALE's phugoid (open loop 0.096 +- 0.32j 1/s at
25 m/s); rate feedback damps the short period.  `command` is pure (the law has no state).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core import flight_dynamics as fd


@dataclass(frozen=True)
class PitchGains:
    k_theta: float  # rad of elevator per rad of pitch above the trim's
    k_q: float  # rad of elevator per rad/s of pitch rate
    limit: float = 0.2  # rad: the largest departure from the trim's elevator


@dataclass(frozen=True)
class Trim:
    pitch: float  # theta*, rad
    elevator: float  # delta_e*, rad


def pitch(C_GB) -> float:
    """theta (rad, nose up positive) of the attitude C_GB (B -> G, paper axes): the elevation of B_y."""
    by = np.asarray(C_GB, float)[:, 1]
    return math.atan2(by[2], math.hypot(by[0], by[1]))


def command(g: PitchGains, trim: Trim, theta: float, q: float) -> float:
    """delta_e (rad, trailing edge down positive) for pitch theta (rad) and pitch rate q (rad/s)."""
    d = g.k_theta * (theta - trim.pitch) + g.k_q * q
    return trim.elevator + min(max(d, -g.limit), g.limit)


BAND = 20.0  # rad/s: the flight-dynamic roots and the low elastic ones the elevator reaches
GRID_THETA = (0.5, 1.0, 2.0, 4.0, 8.0)  # rad/rad
GRID_Q = (0.0, 0.5, 1.0, 2.0, 4.0)  # rad/(rad/s)


@dataclass(frozen=True)
class Design:
    gains: PitchGains
    damping: float  # the least damping ratio of the closed loop's longitudinal flight roots (below BAND)
    open_loop: float  # the same of the open loop (-inf: a root below BAND is unstable)
    table: tuple  # ((k_theta, k_q, least damping ratio or -inf where a root below BAND is unstable), ...)


def closed_loop(model, g: PitchGains) -> np.ndarray:
    """A + b (k_theta e_theta + k_q e_q)^T of the linear model (core.flight_dynamics.FlightModel): the
    law's small-signal loop, the saturation left out."""
    n = model.A.shape[0]
    k = np.zeros(n)
    k[model.pitch] = g.k_theta
    k[model.pitch_rate] = g.k_q
    return model.A + np.outer(model.B[:, 0], k)


def least_damping(model, A) -> float:
    """The least damping ratio of the longitudinal flight roots of A below BAND; -inf if any root below BAND
    lies in the right half plane."""
    rs = fd.roots(replace(model, A=A))
    band = [r for r in rs if fd.ZERO_ROOT < abs(r.s) < BAND]
    if any(r.s.real > 0 for r in band):
        return -math.inf
    lon = [r.damping_ratio for r in band if r.kind == "flight" and r.longitudinal > 0.5]
    return min(lon) if lon else 1.0


def gains_for(case, res, limit: float = PitchGains.limit) -> Design:
    """design() on the linearization about the trim `res` of `case` (core.trim.trim)."""
    return design(fd.linearize_trim(case, res), limit=limit)


def design(model, grid_theta=GRID_THETA, grid_q=GRID_Q, limit: float = PitchGains.limit) -> Design:
    """The gains for the linear model about the trim (core.flight_dynamics.linearize_trim): module docstring."""
    best, table = None, []
    for kt in sorted(grid_theta):
        for kq in sorted(grid_q):
            g = PitchGains(kt, kq, limit)
            z = least_damping(model, closed_loop(model, g))
            table.append((kt, kq, z))
            if best is None or z > best[1]:
                best = (g, z)
    return Design(best[0], best[1], least_damping(model, model.A), tuple(table))


@dataclass(frozen=True)
class Flight:
    """A run of the law in the loop (`fly`): per step k, the state's time, pitch, pitch rate and the command
    held over the step from it."""
    t: np.ndarray
    pitch: np.ndarray  # rad
    pitch_rate: np.ndarray  # rad/s
    elevator: np.ndarray  # rad
    error: str | None


def fly(case, trim: Trim, gains: PitchGains | None, surface: str = "elevator") -> Flight:
    """`case` (transient.initial: trim, its controls at the trim: core.trim.trimmed_case) flown by
    core.solvers.simulate with the law sampling every state and its command held over the step, as a
    controller in lock-step with the solver node does; gains None: the trim's elevator held (open loop)."""
    from ..core import solvers
    from ..core.rigid_body import quat_to_matrix

    system, _, _ = solvers.build_system(case)
    rows = []

    def law(s):
        theta, q = pitch(quat_to_matrix(np.asarray(s.pose.zeta, float))), float(s.u[3])
        d = trim.elevator if gains is None else command(gains, trim, theta, q)
        rows.append((s.t, theta, q, d))
        return {"deflections": {surface: (d, 0.0)}}

    r = solvers.simulate(case, system, record_nodes=False, inputs_of=law)
    a = np.array(rows).reshape(-1, 4)
    return Flight(a[:, 0], a[:, 1], a[:, 2], a[:, 3], r.error)
