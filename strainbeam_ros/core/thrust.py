"""Thrust as an actuator: the magnitudes a run applies to the case's engines (model.Thrust).

Each engine is a follower point load of the case (force = thrust * direction in the local frame w at
its station, Case.point_loads[point_load]), so every solution takes it through the one point-load path
(step.s2_loads.point_loads: the station's own frame turns the force with the structure).  Until it is
commanded an engine follows the case's schedule (thrust * f(t)), exactly as `strainbeam simulate`
applies it; a command replaces the schedule from then on.  Like a real engine's controller, a command
beyond [min_thrust, max_thrust] is saturated (not refused), and the applied thrust moves toward it at
most max_rate * dt per step.
"""
from __future__ import annotations

import math

import numpy as np

from .model import Case


class ThrustActuators:
    """The applied thrust of each engine of a case, advanced once per time step."""

    def __init__(self, case: Case):
        self.case = case
        self.names = [th.name for th in case.thrust]
        self.index = {n: i for i, n in enumerate(self.names)}
        self.clipped = 0  # command entries saturated at min_thrust or max_thrust
        self.reset(0.0)

    def reset(self, t: float):
        self.target: list[float | None] = [None] * len(self.names)  # None: the case's schedule
        self.applied = scheduled(self.case, t)
        self.rate = np.zeros(len(self.names))  # N/s over the last step

    def command(self, name: str, value: float) -> float:
        """Aim engine `name` at `value` N, saturated at its limits; the target it takes."""
        i = self.index[name]
        th = self.case.thrust[i]
        target = min(max(float(value), th.min_thrust), th.max_thrust)
        if target != value:
            self.clipped += 1
        self.target[i] = target
        return target

    def advance(self, t_next: float, dt: float):
        """The applied thrust over the step ending at t_next: the target reached at up to max_rate."""
        before = self.applied.copy()
        plan = scheduled(self.case, t_next)
        for i, th in enumerate(self.case.thrust):
            goal = plan[i] if self.target[i] is None else self.target[i]
            lim = th.max_rate * dt if self.target[i] is not None else math.inf
            if abs(goal - self.applied[i]) <= lim:
                self.applied[i] = goal
            else:
                self.applied[i] += math.copysign(lim, goal - self.applied[i])
        self.rate = (self.applied - before) / dt if dt > 0 else np.zeros_like(before)

    def point_forces(self) -> dict:
        """{point-load index: force (3,) in w} of every engine: the run-time replacement of those point loads'
        case force and schedule (system.step_inputs_arrays)."""
        return {th.point_load: self.applied[i] * np.asarray(th.direction, float)
                for i, th in enumerate(self.case.thrust)}


def scheduled(case: Case, t: float) -> np.ndarray:
    """The case's thrust (N) of each engine at t, thrust * f(t): what `simulate` applies (config keeps it
    within the limits)."""
    return np.array([th.thrust * case.point_loads[th.point_load].time(t) for th in case.thrust], float)
