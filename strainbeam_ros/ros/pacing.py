"""Real-time pacing of the solver's steps: when a step is due, how late it was released, which
steps missed their deadline.  No rclpy here (the solver node's loop calls it; tested on its own).

Step k+1 (the state at t_{k+1}) is due at the wall time W(t_{k+1}) = wall0 + (t_{k+1} - sim0) / rate:
the simulation never runs ahead of the wall clock.  Its release jitter is the wall time from W(t_{k+1})
to the moment the step starts; it misses its deadline when its outputs are not published before the
next step is due, W(t_{k+2}) (the graph fell a step behind).  Jitter is kept in a histogram of
10 us bins up to 100 ms (the maximum exactly), so its percentiles cost nothing per step.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import time

import numpy as np

BIN_S = 1e-5
N_BINS = 10_000
SPIN_MARGIN_S = 0.002  # wake from spinning this long before a step is due, then sleep to it
# SCHED_FIFO priorities a node may ask for: 99 is left to the kernel's own watchdog threads
MAX_PRIORITY = 98
_MCL_CURRENT, _MCL_FUTURE = 1, 2


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def realtime_scheduling(priority: int) -> str | None:
    """Run every thread of this process (rclpy's and the DDS library's; threads made later inherit it)
    under SCHED_FIFO at `priority`, and lock its memory, so that other jobs on the machine cannot delay
    a paced step: what ros2_control's realtime_tools does for a controller manager.  priority 0 puts the
    threads back under the normal policy (SCHED_OTHER) and unlocks memory.  Returns None, or the one
    reason it could not (no CAP_SYS_NICE: not root and no rtprio limit); the process goes on unchanged."""
    if not 0 <= priority <= MAX_PRIORITY:
        raise ValueError(f"realtime priority must be 0 (off) to {MAX_PRIORITY}, got {priority}")
    if not hasattr(os, "sched_setscheduler"):
        return "this system has no SCHED_FIFO"
    policy = os.SCHED_FIFO if priority else os.SCHED_OTHER
    param = os.sched_param(priority)
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, policy, param)
        except ProcessLookupError:  # a thread that ended meanwhile
            continue
        except PermissionError:
            return (f"SCHED_FIFO priority {priority} not permitted (needs root, CAP_SYS_NICE or an rtprio "
                    f"limit in /etc/security/limits.conf): running under the normal scheduler")
    libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    # paging in a step's memory after a stall elsewhere would be a stall of its own; not fatal if refused
    if priority:
        libc.mlockall(_MCL_CURRENT | _MCL_FUTURE)
    else:
        libc.munlockall()
    return None


def scheduler_name() -> str:
    """The calling thread's policy as /diagnostics reports it: "fifo <priority>" or "other"."""
    if not hasattr(os, "sched_getscheduler"):
        return "other"
    if os.sched_getscheduler(0) == os.SCHED_FIFO:
        return f"fifo {os.sched_getparam(0).sched_priority}"
    return "other"


class Pacer:
    def __init__(self, rate: float, dt: float, sim0: float, clock=time.monotonic):
        self.clock = clock
        self.dt = dt
        self.hist = np.zeros(N_BINS, dtype=np.int64)
        self.max_jitter = 0.0
        self.step_hist = np.zeros(N_BINS, dtype=np.int64)  # wall time from release to published
        self.max_step = 0.0
        self._start = None
        self.released = 0
        self.missed = 0
        self.anchor(rate, sim0)

    def anchor(self, rate: float, sim: float):
        """(Re)start the pacing at `rate` from sim time `sim` now (start, rate change, resume)."""
        self.rate = rate
        self.wall0, self.sim0 = self.clock(), sim

    def due(self, t_next: float) -> float:
        """Wall time at which the step ending at t_next is due."""
        return self.wall0 + (t_next - self.sim0) / self.rate

    def wait_for(self, t_next: float, spin) -> bool:
        """Before the step ending at t_next: True when it is due now.  Otherwise serves callbacks with
        spin(timeout) until SPIN_MARGIN_S before it is due and returns False (the caller loops), or
        sleeps the last stretch and returns True."""
        left = self.due(t_next) - self.clock()
        if left > SPIN_MARGIN_S:
            spin(min(left - SPIN_MARGIN_S, 0.05))
            return False
        if left > 0:
            time.sleep(left)
        return True

    def released_at(self, t_next: float, now: float | None = None):
        """The step ending at t_next starts now: record its release jitter."""
        now = self.clock() if now is None else now
        self._start = now
        j = max(now - self.due(t_next), 0.0)
        self.hist[min(int(j / BIN_S), N_BINS - 1)] += 1
        self.max_jitter = max(self.max_jitter, j)
        self.released += 1

    def finished(self, t_next: float, now: float | None = None):
        """The step ending at t_next has published: a miss if the next step is already due."""
        now = self.clock() if now is None else now
        if self._start is not None:
            d = now - self._start
            self.step_hist[min(int(d / BIN_S), N_BINS - 1)] += 1
            self.max_step = max(self.max_step, d)
        if now > self.due(t_next + self.dt):
            self.missed += 1

    def percentile(self, q: float, hist=None) -> float:
        """Release jitter (s) at percentile q (0-100), to the bin's upper edge; 0 before any step.
        `hist`: the step-time histogram instead."""
        h = self.hist if hist is None else hist
        total = int(h.sum()) if hist is not None else self.released
        if not total:
            return 0.0
        c = np.cumsum(h)
        k = int(np.searchsorted(c, q / 100.0 * total))
        return min((k + 1) * BIN_S, self.max_jitter if hist is None else self.max_step)

    def summary(self) -> dict:
        return {"release_jitter_p50_ms": f"{1e3 * self.percentile(50):.3f}",
                "release_jitter_p99_ms": f"{1e3 * self.percentile(99):.3f}",
                "release_jitter_max_ms": f"{1e3 * self.max_jitter:.3f}",
                "missed_deadlines": self.missed, "paced_steps": self.released,
                "step_wall_p50_ms": f"{1e3 * self.percentile(50, self.step_hist):.3f}",
                "step_wall_p99_ms": f"{1e3 * self.percentile(99, self.step_hist):.3f}",
                "step_wall_max_ms": f"{1e3 * self.max_step:.3f}"}
