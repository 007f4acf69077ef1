"""Pitch-attitude hold of the conventional HALE through a 1-cosine gust (control/attitude_hold.py; issue 12,
item 8: "attitude hold through a 1-cos gust: pitch excursion at most half of open loop").

From the trim at 25 m/s (hale_aircraft, 8 elements per wing half to keep the test short), a 1.5 m/s upward
gust 20 m long, its front 5 m ahead of B: open loop (the trim's elevator held) against the law with the gains
designed on the linearization about the trim (core.flight_dynamics), the law sampling every state and its
command held over the step, as in lock-step with the solver node.

* The linearization's phugoid is unstable (Patil et al.'s flexible HALE); the designed gains make every
  root below attitude_hold.BAND stable, the longitudinal flight roots damped.
* Closed loop, the largest pitch excursion from the trim's over the run is at most half the open loop's.
* The sign conventions: a positive elevator (trailing edge down) pitches the nose down, and the gust first
  pitches the aircraft nose up (the wing's lift ahead of the centre of mass) and then down (the tail's).
"""
from dataclasses import replace

import numpy as np
import pytest

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.control import attitude_hold as ah
from strainbeam_ros.core import flight_dynamics as fd, trim as tr
from strainbeam_ros.core.rigid_body import quat_to_matrix

COARSE = ["structure.members.0.elements=8", "structure.members.1.elements=8"]
GUST = "aero.gust={amplitude: 1.5, length: 20.0, start: 5.0}"
RUN = ["transient.initial=trim", "transient.duration=4.0", GUST]
FIGURE = 0.5  # the issue's: closed-loop pitch excursion at most half of open loop


@pytest.fixture(scope="module")
def hold():
    case = load_case(resolve_case_path("hale_aircraft"), COARSE + RUN)
    res = tr.trim(case)
    model = fd.linearize_trim(case, res)
    design = ah.design(model)
    flying = tr.trimmed_case(case, res)
    trim = ah.Trim(res.pitch, res.elevator)
    return model, design, trim, ah.fly(flying, trim, None), ah.fly(flying, trim, design.gains)


def test_the_gains_from_the_linearization_stabilize_the_phugoid(hold):
    model, design, _, _, _ = hold
    assert design.open_loop == -np.inf  # the open loop has an unstable root below BAND: the phugoid
    s = np.linalg.eigvals(ah.closed_loop(model, design.gains))
    band = s[(np.abs(s) > fd.ZERO_ROOT) & (np.abs(s) < ah.BAND)]
    assert band.real.max() < 0.0
    assert design.damping >= 0.5
    assert design.gains.k_theta > 0 and design.gains.k_q >= 0  # opposing a nose-up excursion with trailing edge down
    # the designed pair is the grid's best; a single gain left at zero does worse
    assert design.damping == max(z for _, _, z in design.table)


def test_attitude_hold_halves_the_pitch_excursion_through_the_gust(hold):
    _, design, trim, open_loop, closed = hold
    assert open_loop.error is None and closed.error is None
    assert len(closed.t) == len(open_loop.t) == 400
    ex_open = np.abs(open_loop.pitch - trim.pitch).max()
    ex_closed = np.abs(closed.pitch - trim.pitch).max()
    ratio = ex_closed / ex_open
    print(f"peak pitch excursion: open loop {np.degrees(ex_open):.4f} deg, closed loop {np.degrees(ex_closed):.4f} deg, "
          f"ratio {ratio:.3f} (asked <= {FIGURE}); gains k_theta {design.gains.k_theta:g}, k_q {design.gains.k_q:g}")
    assert np.degrees(ex_open) > 0.1  # the gust is felt
    assert ratio <= FIGURE
    # the law did act, within its authority
    assert 0 < np.abs(closed.elevator - trim.elevator).max() <= design.gains.limit
    np.testing.assert_array_equal(open_loop.elevator, trim.elevator)


def test_signs_elevator_down_pitches_nose_down_and_the_gust_pitches_down_then_up(hold):
    model, _, trim, open_loop, _ = hold
    # the linear model's direct response of the pitch rate to the elevator, through the pitch after a
    # short time (the elevator's moment on the tail's 10 m arm): nose down
    from scipy.linalg import expm
    n = model.A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n], M[:n, n] = model.A, model.B[:, 0]
    y = expm(0.2 * M)[:n, n]  # response to a unit step of elevator after 0.2 s
    assert y[model.pitch] < 0.0
    # the gust lifts the wing first: its lift acts at the quarter chord, 0.25 m ahead of B's origin, while the
    # centre of mass lies 0.13 m behind it (boom and tails 10 m aft): nose up; then it lifts the tail, nose down
    d = open_loop.pitch - trim.pitch
    first = np.argmax(np.abs(d) > 0.2 * np.abs(d).max())
    assert d[first] > 0.0
    assert d[first:].min() < 0.0
