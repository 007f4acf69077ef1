"""Strain feedback to a trailing-edge flap: an active flutter suppressor for the HALE wing's LCO.

The root torsion gauge (+45 deg shear gauge) reads eps(t).  Its slow part (the static
aeroelastic twist) is removed by a washout, a first-order low-pass eps_bar with time
constant tau_w well below the flutter frequency, and the flap is driven against the rest:

    delta = -K (eps - eps_bar),   clipped to the flap's limits.

Why this law: linearizing the 25 m/s wing about its static state (core.flutter.linearize
plus finite differences of the flap input and of the gauge reading) gives an unstable
bending-torsion root at 1.34 Hz (growth rate +0.16 1/s, the root the LCO grows from).
Feeding the torsion strain back with K = 100 moves every root into the left half plane
(largest real part -0.56 1/s); rate feedback of the bending gauge destabilizes the
high-frequency modes instead (see docs/controller.md).  State is explicit; `update` is pure.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StrainGains:
    gain: float = 100.0  # rad of flap per unit strain
    washout: float = 2.0  # s, time constant of the static-strain estimate (corner 0.08 Hz)
    limit: float = 0.2  # rad


@dataclass(frozen=True)
class WashoutState:
    t: float | None = None
    mean: float = 0.0


def update(g: StrainGains, s: WashoutState, t: float, eps: float) -> tuple[WashoutState, float]:
    """One controller sample: the new state and the flap deflection (rad, trailing edge down positive)."""
    if s.t is None:
        # start from the first reading: no kick when the loop closes on a deformed wing
        return WashoutState(t, eps), 0.0
    dt = max(t - s.t, 0.0)
    mean = s.mean + dt / (g.washout + dt) * (eps - s.mean)  # backward-Euler low-pass
    return WashoutState(t, mean), _clip(-g.gain * (eps - mean), g.limit)


def _clip(x: float, lim: float) -> float:
    return min(max(x, -lim), lim)
