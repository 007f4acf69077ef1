"""Real-time pacing bookkeeping (ros/pacing.py) on a simulated clock: due times, release jitter
percentiles, missed deadlines, re-anchoring."""
import pytest

from strainbeam_ros.ros.pacing import BIN_S, SPIN_MARGIN_S, Pacer


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


def test_steps_are_due_when_the_wall_clock_reaches_their_sim_time():
    c = Clock()
    p = Pacer(rate=2.0, dt=0.01, sim0=5.0, clock=c)
    assert p.due(5.01) == pytest.approx(100.005)
    spun = []
    assert not p.wait_for(5.01, spun.append)  # 5 ms ahead: serve callbacks, wake before it is due
    assert spun and spun[0] == pytest.approx(0.005 - SPIN_MARGIN_S)
    c.t = 100.006
    assert p.wait_for(5.01, spun.append) and len(spun) == 1  # overdue: release at once


def test_jitter_percentiles_and_missed_deadlines():
    c = Clock(0.0)
    p = Pacer(rate=1.0, dt=0.01, sim0=0.0, clock=c)
    lates = [0.0001] * 98 + [0.0015, 0.004]
    for k, late in enumerate(lates):
        t_next = 0.01 * (k + 1)
        c.t = p.due(t_next) + late
        p.released_at(t_next)
        c.t += 0.003 if k < 99 else 0.012  # the last step overruns the next step's due time
        p.finished(t_next)
    assert p.released == 100 and p.missed == 1
    assert p.percentile(50) == pytest.approx(0.0001, abs=BIN_S)
    assert p.percentile(99) == pytest.approx(0.0015, abs=BIN_S)
    assert p.max_jitter == pytest.approx(0.004)
    s = p.summary()
    assert s["missed_deadlines"] == 1 and s["release_jitter_max_ms"] == "4.000"
    assert p.percentile(50, p.step_hist) == pytest.approx(0.003, abs=2 * BIN_S) and p.max_step == pytest.approx(0.012)


def test_reanchoring_does_not_catch_up():
    c = Clock(0.0)
    p = Pacer(rate=1.0, dt=0.01, sim0=0.0, clock=c)
    c.t = 7.0  # paused for 7 s at sim time 0.5
    p.anchor(0.5, 0.5)
    assert p.due(0.51) == pytest.approx(7.02)  # half speed from now, not 6.5 s of backlog
