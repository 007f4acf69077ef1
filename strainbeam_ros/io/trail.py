"""The body's path as a line: the points it passed, thinned to a bounded count (beam/markers and the
rerun view draw it at every sample, so it must not grow with the run)."""
from __future__ import annotations

import math

import numpy as np


class Trail:
    """Positions added in time order; at most `cap` kept: when full, every other one is dropped and from
    then on only every stride-th new one is kept, so the kept points stay evenly spaced in time.  The
    newest position always ends the path.  A time earlier than the last (a reset, a replay's rewind) starts
    it over; the same time again is ignored (one state built into several messages)."""

    def __init__(self, cap: int = 500):
        self.cap = int(cap)
        self.reset()

    def reset(self) -> None:
        self._pts: list[np.ndarray] = []
        self._stride = 1
        self._seen = 0
        self._t = -math.inf
        self._last: np.ndarray | None = None

    def add(self, t: float, p) -> None:
        if t < self._t:
            self.reset()
        elif t == self._t:
            return
        p = np.array(p, float).reshape(3)
        self._t, self._last = t, p
        if self._seen % self._stride == 0:
            self._pts.append(p)
            if len(self._pts) > self.cap:
                self._pts = self._pts[::2]
                self._stride *= 2
        self._seen += 1

    def points(self) -> np.ndarray:
        """(n, 3): the kept positions, the newest last."""
        pts = self._pts if self._last is None or (self._pts and self._pts[-1] is self._last) else [*self._pts, self._last]
        return np.array(pts, float).reshape(-1, 3)
