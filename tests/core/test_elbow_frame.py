"""The elbow frame transient (Simo & Vu-Quoc, CMAME 66, 1988; AeroBeams.jl's elbowFrame test): two 10 m legs
at 90 degrees, the second hung at the first's tip, clamped at the first's root; an out-of-plane elbow force
0 -> 50 N over 1 s and back to 0 at 2 s, then free vibration to 30 s.  The out-of-plane displacement of the
elbow and of the tip against the published histories (digitized from the paper's figure,
tests/core/data/elbow_frame_reference.txt)."""
import pathlib

import numpy as np
import pytest

from cases import case
from strainbeam_ros.core import solvers

REF = pathlib.Path(__file__).resolve().parent / "data" / "elbow_frame_reference.txt"


def _reference():
    rows = [np.array(line.split(), float) for line in REF.read_text().splitlines() if not line.startswith("#")]
    return {"elbow": (rows[0], rows[1]), "tip": (rows[2], rows[3])}


@pytest.fixture(scope="module")
def run():
    c = case("elbow_frame")
    system, _, _ = solvers.build_system(c)
    r = solvers.simulate(c, system, record_nodes=True)
    assert r.error is None, r.error
    N = np.array(r.nodes)
    asm = system.asm
    return np.array(r.t), {"elbow": N[:, asm.tip_node(0), 2], "tip": N[:, asm.tip_node(1), 2]}


def test_elbow_frame_case_is_the_published_frame(run):
    c = case("elbow_frame")
    leg1, leg2 = c.structure.members
    assert (leg2.parent, leg2.parent_s) == (0, leg1.length)
    t, u = run
    assert t[-1] == pytest.approx(30.0)
    # the force history: 25 N at 0.5 and 1.5 s, 50 N at 1 s, none from 2 s on
    f = c.point_loads[0]
    assert [50 * f.time(x) for x in (0.5, 1.0, 1.5, 2.0, 5.0)] == pytest.approx([25, 50, 25, 0, 0])


@pytest.mark.parametrize("point", ["elbow", "tip"])
def test_elbow_frame_extremes_match_simo_vu_quoc(run, point):
    t, u = run
    tr, ur = _reference()[point]
    y = u[point]
    # the largest upward and downward excursion over the 30 s, and when: within 5 % (measured: elbow
    # +6.107 / -4.060 m against +6.105 / -3.871 (+0.03 %, +4.9 %), tip +8.248 / -9.731 against +8.295 / -9.673
    # (-0.6 %, +0.6 %); the same to 0.5 % with 10 elements per leg or dt / 2)
    for pick in (np.argmax, np.argmin):
        i, j = pick(y), pick(ur)
        assert y[i] == pytest.approx(ur[j], rel=0.05), (point, pick.__name__, y[i], ur[j])
        assert abs(t[i] - tr[j]) < 0.5
    # and the whole history: rms difference at the digitized points under 5 % of the peak-to-peak
    # (measured: 3.4 % elbow, 1.8 % tip)
    rms = np.sqrt(np.mean((np.interp(tr, t, y) - ur) ** 2))
    assert rms < 0.05 * np.ptp(ur), rms
