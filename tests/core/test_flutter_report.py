"""Flutter that finds flutter: the stability rule that tells numerical noise from instability, every
crossing with its speed, frequency and mode, and the roots above the report's band counted and listed.

The shipped HALE case (paper III.C-D, 2 deg root pitch, 20 km, gravity off) swept with the CLI's default
speeds about the undeformed shape: undamped edge roots grow at ~1e-4 1/s (damping ratio ~ -1e-5) from
the first speed on, the real flutter root passes Re s = 0 near 32 m/s.  Paper Table 7 (linear): 32.2
m/s, 3.60 Hz; divergence 37.29 m/s (Patil, Hodges & Cesnik 2001)."""
import json

import numpy as np
import pytest

from cases import case
from strainbeam_ros import cli
from strainbeam_ros.core import flutter
from strainbeam_ros.core.flutter import Roots

U_F, F_F, U_D = 32.2, 3.60, 37.29


@pytest.fixture(scope="module")
def hale():
    c = case("hale_wing_aero")
    return flutter.sweep(c, np.linspace(0.5, 1.6, 23) * c.aero.speed)  # the CLI's default sweep


def test_shipped_case_default_sweep_finds_the_32_ms_flutter(hale):
    assert hale.flutter_speed == pytest.approx(U_F, rel=0.02)  # ours 32.13
    assert hale.flutter_frequency_hz == pytest.approx(F_F, rel=0.02)  # ours 3.59
    assert hale.divergence_speed == pytest.approx(U_D, rel=0.01)  # ours 37.22
    # the bending-torsion flutter of this wing: torsion-dominated, with 2nd flat bending in it
    assert hale.flutter_mode == "1st torsion"
    fl = [c for c in hale.crossings if c.kind == "flutter"][0]
    assert [m for m, _ in fl.participation][:2] == ["1st torsion", "2nd flat bending"]
    assert fl.between[0] < fl.speed < fl.between[1] and fl.destabilizing
    assert [c.kind for c in hale.crossings] == ["flutter", "divergence"]
    assert hale.unstable_at_start == ()


def test_the_noise_roots_grow_but_stay_inside_the_rule(hale):
    # what hid the crossing: undamped edge roots with Re s > 0 at every speed, |zeta| ~ 1e-5
    first = hale.sweep[0].eigenvalues
    noise = first[(first.real > 0) & (np.abs(first.imag) > 1.0)]
    assert noise.size and np.abs(noise.real / np.abs(noise)).max() < 0.1 * flutter.NOISE_DAMPING_RATIO
    assert not flutter.unstable(noise).any()
    # the flutter root 0.4 m/s past its crossing is 40 times beyond the rule (zeta = -5e-3)
    after = next(r for r in hale.sweep if r.speed > hale.flutter_speed).eigenvalues
    s = after[np.argmax(flutter.margin(after))]
    assert -s.real / abs(s) < -40 * flutter.NOISE_DAMPING_RATIO


def test_roots_are_labelled_with_the_normal_modes_of_paper_table6(hale):
    r = hale.sweep[0]  # 12.5 m/s: the edge modes are nearly those in vacuo (5.05, 31.6 Hz)
    s = r.eigenvalues
    for f_hz, name in ((5.05, "1st edge bending"), (31.7, "2nd edge bending")):
        j = int(np.argmin(np.abs(s - 2j * np.pi * f_hz)))
        assert r.labels[j] == name
    # 20 strips x 6 Peters states: 120 inflow lag roots, the other 160 are the 80 strains' (q, q_dot)
    # (121 measured: one heavily aero-damped flat-bending root sits at the line)
    assert abs(sum(lab == "inflow" for lab in r.labels) - 120) <= 2


def _roots(U, s, labels):
    return Roots(float(U), np.array(s, complex), np.zeros(3), tuple(labels))


def test_every_crossing_is_listed_with_speed_frequency_and_mode_and_high_roots_are_searched():
    w1, w2 = 2 * np.pi * 3.0, 2 * np.pi * 200.0  # a low flutter root and one above the 50 Hz band
    names = ("a", "a", "hump", "hump", "high", "high", "div")
    sweep = tuple(_roots(U, [g1 + 1j * w1, g1 - 1j * w1, gh + 1j * 10, gh - 1j * 10, g2 + 1j * w2, g2 - 1j * w2, d],
                         names)
                  for U, g1, gh, g2, d in ((10, -1.0, -0.5, -2.0, -3.0), (20, 1.0, 0.5, -1.0, -1.0),
                                           (30, 2.0, -0.5, 3.0, 1.0)))
    res = flutter._crossings(sweep)
    got = sorted((round(c.speed, 9), c.kind, round(c.frequency_hz, 9), c.mode, c.destabilizing)
                 for c in res.crossings)
    f_hump = round(10 / (2 * np.pi), 9)
    assert got == [(15.0, "flutter", f_hump, "hump", True), (15.0, "flutter", 3.0, "a", True),
                   (22.5, "flutter", 200.0, "high", True),  # above the band: found like the others
                   (25.0, "divergence", 0.0, "div", True), (25.0, "flutter", f_hump, "hump", False)]
    assert res.flutter_speed == 15.0 and res.divergence_speed == 25.0
    rep = flutter.report(res)
    last = rep["sweep"][-1]
    assert last["above_cutoff"]["count"] == 1 and last["above_cutoff"]["unstable"] == 1
    assert last["above_cutoff"]["roots"][0]["frequency_hz"] == pytest.approx(200.0)
    assert len(rep["crossings"]) == 5 and json.dumps(rep)


def test_unstable_at_the_first_speed_is_reported_not_taken_for_a_crossing():
    w = 2 * np.pi * 2.0
    sweep = (_roots(10, [0.5 + 1j * w, 0.5 - 1j * w], "bb"), _roots(20, [1.0 + 1j * w, 1.0 - 1j * w], "bb"))
    res = flutter._crossings(sweep)
    assert res.flutter_speed is None and res.crossings == ()
    assert [lab for _, lab in res.unstable_at_start] == ["b"]


def test_stability_rule_is_a_damping_ratio_for_oscillatory_roots():
    zeta = flutter.NOISE_DAMPING_RATIO
    w = np.array([1.0, 30.0, 2e3, 5e4])
    assert not flutter.unstable(0.5 * zeta * w + 1j * w).any()  # inside the noise band at any frequency
    assert flutter.unstable(2.0 * zeta * w + 1j * w).all()
    assert flutter.unstable(np.array([1e-6 + 0j])).all()  # a real root: above round-off is divergence
    assert not flutter.unstable(np.array([-1e-6 + 0j, 1e-10 + 0j])).any()


def test_cli_flutter_json_default_sweep(capsys):
    assert cli.main(["flutter", "hale_wing_aero", "--about", "undeformed", "--speeds", "30:34:5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["flutter_speed_m_s"] == pytest.approx(U_F, rel=0.02)
    assert out["flutter_mode"] == "1st torsion" and out["crossings"][0]["kind"] == "flutter"
    assert out["stability_rule"]["noise_damping_ratio"] == flutter.NOISE_DAMPING_RATIO
    for sp in out["sweep"]:
        s = sp["above_cutoff"]
        assert s["cutoff_hz"] == flutter.REPORT_BAND_HZ and s["count"] == len(s["roots"]) > 0
        assert all(r["frequency_hz"] >= flutter.REPORT_BAND_HZ * 0.999 or abs(r["imag"]) < 1e-3 for r in s["roots"])
