"""The Helios-like flying wing of Patil & Hodges (2006) (config/cases/helios.yaml, docs/trim.md).

* The case is the paper's aircraft: 72.8 m projected span, the outer 40 ft sections 10 deg up, the mass
  from the paper's 6 lb/ft wing, 60 + 2 x 50 lb pods and the payload.
* Trim at 40 ft/s: lift + thrust's vertical = weight, thrust = drag, the five engines share the thrust.
* Against the paper's trim curves (digitized, tests/core/data/helios_trim_reference.txt).  The paper's
  airfoil is not Eq. 13's flat plate: c_m0 = 0.025 (nose up) and a flap of c_l_delta = 1.0 / rad, so its
  trim holds about 6 deg of flap (trailing edge down) whose lift unloads the angle of attack; our strips
  have no c_m0 and Theodorsen's flap, c_l_delta = 2 (sqrt(1 - e^2) + acos e) = 3.83 / rad at the 75 %
  hinge, and trim with a fraction of a degree.  Strip theory with 2 pi on every strip gives, at the same
  lift, alpha_ref = alpha_ours + (c_l_delta,ours delta_ours - 1.0 delta_ref) / (2 pi): the published
  angle from ours and the two flaps' lift.  Rigid: within 2 % (digitization ~0.3 %, the thrust's vertical
  share ~0.3 % of the weight, ours 460-880 N against the paper's 185 N).  Flexible: within 7 % (the
  flexible wings differ further: Eq. 13's drag, 3-5 times the paper's, twists the bent wing nose up, the
  wash-in docs/trim.md finds on the conventional HALE).  Uncorrected, ours are 16-25 % above the rigid
  curve: the airfoil, not the structure.
* `strainbeam modes helios --trim` runs: the heading root is zero and, the aircraft being symmetric, every
  flight root is purely longitudinal or purely lateral.
* Flight dynamics about trim: with Eq. 13's drag off, the rigid aircraft has a lightly damped phugoid
  below Lanchester's sqrt(2) g / U (its pitch damping adds to the path's inertia).
"""
import json
from pathlib import Path

import numpy as np
import pytest

from strainbeam_ros.cli import main
from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import flight_dynamics as fd
from strainbeam_ros.core import structure as stc
from strainbeam_ros.core import trim as tr

G = 9.80665
FT, LB = 0.3048, 0.45359237
U = 40 * FT
DATA = Path(__file__).parent / "data" / "helios_trim_reference.txt"
# 6 lb/ft (8.929 kg/m) over six 40 ft sections, the 60 lb centre pod and two 50 lb pods
MASS_EMPTY = 8.929 * 6 * 40 * FT + (60 + 2 * 50) * LB
CL_DELTA_PAPER = 1.0  # the paper's flap lift slope, per rad (AeroBeams.jl's HeliosWingAirfoil)
E_HINGE = 2 * 0.75 - 1  # Theodorsen's hinge coordinate of the 75 % flap
CL_DELTA_OURS = 2 * (np.sqrt(1 - E_HINGE ** 2) + np.arccos(E_HINGE))


def _reference():
    rows = [np.array(line.split(), float) for line in DATA.read_text().splitlines() if not line.startswith("#")]
    names = ("aoa_flexible", "aoa_rigid", "delta_flexible", "delta_rigid")
    return {n: (rows[2 * i], rows[2 * i + 1]) for i, n in enumerate(names)}


REF = _reference()


def _ref(name, payload_lb):
    x, y = REF[name]
    if payload_lb > x[-1]:  # 500 lb, just past the last digitized point: extend the last segment
        return y[-1] + (y[-1] - y[-2]) / (x[-1] - x[-2]) * (payload_lb - x[-1])
    return float(np.interp(payload_lb, x, y))


def _case(payload_lb=None, *extra):
    sets = list(extra)
    if payload_lb is not None:
        sets.append(f"structure.point_masses.0.mass={payload_lb * LB}")
    return load_case(resolve_case_path("helios"), sets)


def test_the_case_is_the_papers_aircraft():
    case = _case()
    asm = stc.assemble(case)
    frames = asm.undeformed_frames()
    tips = {m.name: frames[asm.node_offsets[i] + 2 * m.elements, :3, 3] for i, m in enumerate(case.structure.members)}
    gamma = np.deg2rad(10.0)
    span = tips["wing_right_outer"][0] - tips["wing_left_outer"][0]
    assert span == pytest.approx(2 * 80 * FT + 2 * 40 * FT * np.cos(gamma), rel=1e-9)  # 72.8 m
    assert span == pytest.approx(72.8, abs=0.05)
    for tip in (tips["wing_right_outer"], tips["wing_left_outer"]):
        assert tip[2] == pytest.approx(40 * FT * np.sin(gamma), rel=1e-9)  # the outer sections rise 2.12 m
    assert case.aero.chord == pytest.approx(8 * FT)
    assert tr.total_mass(case) == pytest.approx(MASS_EMPTY + 250 * LB, rel=1e-4)  # the default: 250 lb
    assert tr.total_mass(_case(0.0)) == pytest.approx(MASS_EMPTY, rel=1e-4)
    # the pods hang 3 ft below the wing on both halves (the left half's w_z points down)
    for pm in case.structure.point_masses:
        wz = frames[asm.node_offsets[pm.member], :3, 2]
        assert wz[2] * pm.offset[2] == pytest.approx(-3 * FT)


@pytest.fixture(scope="module")
def trims():
    out = {}
    for payload in (0.0, 250.0, 500.0):
        case = _case(payload)
        out[payload] = (case, tr.trim(case, U), tr.trim(case, U, rigid=True))
    return out


def test_trim_balances_lift_weight_and_thrust_drag(trims):
    case, res, _ = trims[250.0]
    W = (MASS_EMPTY + 250 * LB) * G
    assert res.weight == pytest.approx(W, rel=1e-4)
    total = res.aero_force + res.thrust_force + np.array([0.0, 0.0, -res.weight])
    np.testing.assert_allclose(total, 0.0, atol=1e-8 * res.weight)
    lift, drag = res.aero_force[2], -res.aero_force[1]
    assert lift + res.thrust_force[2] == pytest.approx(res.weight, rel=1e-9)
    assert res.thrust_force[1] == pytest.approx(drag, rel=1e-8)
    assert drag > 0.01 * res.weight
    assert res.residual < 1e-9
    assert np.abs(res.body_residual).max() < 1e-6 * res.weight  # lateral rows too, by symmetry
    shares = np.array(list(res.engines.values()))
    assert shares.size == 5
    np.testing.assert_allclose(shares, res.thrust / 5, rtol=1e-12)
    # the flexible wing bends up by metres at the tip (Patil & Hodges: a strongly deformed flying wing)
    assert 2.0 < res.kin.G[stc.assemble(case).node_offsets[1] + 2 * 5, 2, 3] - 40 * FT * np.sin(np.deg2rad(10)) < 8.0


@pytest.mark.parametrize("payload", [0.0, 250.0, 500.0])
def test_rigid_trim_is_the_papers_once_the_airfoils_flap_lift_is_exchanged(trims, payload):
    _, _, rig = trims[payload]
    ref = _ref("aoa_rigid", payload)
    ours = rig.root_aoa
    corrected = ours + (CL_DELTA_OURS * rig.elevator - CL_DELTA_PAPER * np.deg2rad(_ref("delta_rigid", payload))) / (2 * np.pi)
    assert np.rad2deg(corrected) == pytest.approx(ref, rel=0.02)
    # uncorrected: the flat plate without the paper's c_m0 needs 15-30 % more
    assert 1.15 < np.rad2deg(ours) / ref < 1.30
    assert abs(rig.elevator) < np.deg2rad(1.0)  # no c_m0 to trim: a fraction of a degree


@pytest.mark.parametrize("payload", [0.0, 250.0, 500.0])
def test_flexible_trim_against_the_paper(trims, payload):
    _, res, _ = trims[payload]
    ref = _ref("aoa_flexible", payload)
    corrected = res.root_aoa + (CL_DELTA_OURS * res.elevator
                                - CL_DELTA_PAPER * np.deg2rad(_ref("delta_flexible", payload))) / (2 * np.pi)
    assert np.rad2deg(corrected) == pytest.approx(ref, rel=0.07)


def test_rigid_phugoid_without_drag_is_slower_than_lanchester():
    sets = ["aero.drag=false"] + [f"loads.thrust.{i}.min_thrust=-300" for i in range(5)]
    case = _case(250.0, *sets)
    res = tr.trim(case, U, rigid=True)
    assert abs(res.thrust) < 1e-6 * res.weight  # no drag, no thrust
    model = fd.linearize_trim(case, res, rigid=True)
    roots = fd.roots(model)
    heading = [r for r in roots if r.label == "heading"]
    assert heading and abs(heading[0].s) < 1e-8  # gravity does not see the heading
    ph = [r for r in roots if r.label == "phugoid" and r.s.imag > 0]
    assert ph, "no phugoid"
    s = ph[0].s
    assert s.real < 0.0  # stable
    assert 0.1 * np.sqrt(2) * G / U < s.imag < np.sqrt(2) * G / U  # below Lanchester's 1.14 rad/s
    assert ph[0].longitudinal > 0.99


def test_modes_about_trim_run_and_separate_by_symmetry(trims, capsys):
    assert main(["modes", "helios", "--trim", "--json", "--count", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    _, res, _ = trims[250.0]  # the case's default payload
    assert out["pitch"] == pytest.approx(res.pitch, rel=1e-6) and out["speed_m_s"] == pytest.approx(U)
    by = {}
    for r in out["flight_roots"]:
        by.setdefault(r["mode"], []).append(r)
    assert abs(complex(by["heading"][0]["real"], by["heading"][0]["imag"])) < 1e-8
    assert "Dutch roll" in by and "roll subsidence" in by and "spiral" in by
    # with Eq. 13's drag the slow longitudinal motion is a real pair, one of them divergent: that pair is
    # the phugoid, not the inflow-coupled heave root just above it
    ph = sorted(complex(r["real"], r["imag"]).real for r in by["phugoid"])
    assert len(ph) == 2 and all(abs(r["imag"]) < 1e-9 for r in by["phugoid"]), by["phugoid"]
    assert ph[0] < 0.0 < ph[1]
    for r in out["flight_roots"]:
        if r["mode"] != "heading":
            assert min(r["longitudinal"], 1.0 - r["longitudinal"]) < 1e-6, r
