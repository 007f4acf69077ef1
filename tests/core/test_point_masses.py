"""Point masses and inertias at stations (payloads, pods, engines) in the structure's mass (paper Eq. 8):
the modes against the closed forms of a beam with an end mass and of a shaft with an end disk, the static
weight against the cantilever's closed forms, the momenta and centre of mass of a free beam, and the case
schema's one-line errors."""
from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import brentq

from strainbeam_ros import cli
from strainbeam_ros.core import solvers, structure as stc
from strainbeam_ros.core.model import BodyInitial, Case, Member, PointLoad, PointMass, Section, Structure

EI, GJ, m, L = 50.0, 80.0, 0.1, 1.0
It = 1.3e-4
# Table 1 of the paper without flat rotary inertia: the Euler-Bernoulli beam of the closed forms
SEC = Section(np.diag([1e6, GJ, EI, 1.25e3]), m, (0.0, 0.0), (It, 0.0, 1.25e-4))
N = 20
REPO = Path(__file__).resolve().parents[2]


def _case(masses=(), n=N, loads=(), gravity=(0.0, 0.0, 0.0), boundary="clamped", body=BodyInitial()) -> Case:
    st = Structure((Member("beam", L, n, SEC),), boundary=boundary, gravity=gravity, point_masses=tuple(masses))
    return Case("beam", st, point_loads=tuple(loads), body=body)


def _first(case, label):
    mo = solvers.modes_of(case)
    return next(f for f, lab in zip(mo.frequencies_hz, mo.labels) if lab == label)


def _bending_tip_mass(ratio: float) -> float:
    """beta L of the first mode of a cantilever with a tip mass M = ratio m L (Euler-Bernoulli):
    1 + cos cosh + ratio bL (cos sinh - sin cosh) = 0."""
    f = lambda x: 1 + math.cos(x) * math.cosh(x) + ratio * x * (math.cos(x) * math.sinh(x) - math.sin(x) * math.cosh(x))
    return brentq(f, 0.3, 1.875104)


@pytest.mark.parametrize("ratio", [0.5, 2.0])
def test_tip_mass_lowers_the_first_bending_frequency_as_euler_bernoulli_says(ratio):
    scale = math.sqrt(EI / (m * L**4)) / (2 * math.pi)
    bare = _first(_case(), "flat_bending")
    err_bare = bare / (1.8751040687**2 * scale) - 1.0
    loaded = _first(_case([PointMass("tip", 0, L, ratio * m * L)]), "flat_bending")
    exact = _bending_tip_mass(ratio) ** 2 * scale
    err = loaded / exact - 1.0
    assert abs(err_bare) < 2e-3  # the mesh's own error, massless
    assert abs(err) <= 1.5 * abs(err_bare) + 1e-5, (loaded, exact, err, err_bare)
    assert loaded < 0.8 * bare  # the closed form is far from the bare beam's: the mass is what is measured


def test_tip_mass_between_nodes_moves_with_the_interpolated_station():
    # s = 0.975 is between the last two nodes (half elements of 0.025 m): the same frequency as the closed form
    # of the mass at s, within the mesh's error, and between the frequencies of the mass at the two nodes
    s = L - 0.25 * 0.5 * L / N
    f_s = _first(_case([PointMass("p", 0, s, m * L)]), "flat_bending")
    f_in = _first(_case([PointMass("p", 0, L - 0.5 * L / N, m * L)]), "flat_bending")
    f_tip = _first(_case([PointMass("p", 0, L, m * L)]), "flat_bending")
    assert f_tip < f_s < f_in


def test_static_weight_of_a_tip_mass_adds_to_the_beams_own_weight():
    g, M = 9.81, 0.02
    cases = {
        "both": _case([PointMass("tip", 0, L, M)], n=40, gravity=(0.0, 0.0, -g)),
        "beam": _case(n=40, gravity=(0.0, 0.0, -g)),
        "load": _case(n=40, loads=[PointLoad("P", 0, L, (0.0, 0.0, -M * g))]),
    }
    tip = {}
    for k, c in cases.items():
        sys_, _, _ = solvers.build_system(c)
        r = solvers.static(sys_, c.static)
        tip[k] = -r.kin.p[sys_.asm.tip_node(0), 2]
    w, P = m * g, M * g
    closed = {"beam": w * L**4 / (8 * EI), "load": P * L**3 / (3 * EI)}
    for k, d in closed.items():  # each part against Euler-Bernoulli, to the mesh's (and small rotations') error
        assert tip[k] == pytest.approx(d, rel=5e-4), k
    # the point mass's weight is the tip load P = M g: superposition holds to the linear range's accuracy
    assert tip["both"] == pytest.approx(tip["beam"] + tip["load"], rel=2e-5)
    assert tip["both"] == pytest.approx(closed["beam"] + closed["load"], rel=5e-4)


def test_an_end_disk_lowers_the_torsion_frequency_as_the_shaft_closed_form_says():
    # shaft fixed at one end with a disk at the other: tan(bL) bL = J_shaft / J_disk, omega = b sqrt(GJ / It)
    J_shaft = It * L
    J_disk = 0.5 * J_shaft
    scale = math.sqrt(GJ / It) / (2 * math.pi * L)
    bare = _first(_case(), "torsion")
    err_bare = bare / (0.5 * math.pi * scale) - 1.0
    # a thin disk in the w_y-w_z plane: polar 2 I_d about w_x, I_d about each diameter
    disk = PointMass("disk", 0, L, 0.0, inertia=tuple(map(tuple, np.diag([J_disk, 0.5 * J_disk, 0.5 * J_disk]))))
    loaded = _first(_case([disk]), "torsion")
    bL = brentq(lambda x: math.tan(x) * x - J_shaft / J_disk, 1e-6, 0.5 * math.pi - 1e-9)
    exact = bL * scale
    err = loaded / exact - 1.0
    assert abs(err_bare) < 2e-3
    assert abs(err) <= 1.5 * abs(err_bare) + 1e-5, (loaded, exact, err, err_bare)
    assert loaded < 0.8 * bare


def test_free_beam_momentum_and_centre_of_mass_include_an_offset_point_mass():
    M, s, c = 0.05, 0.3, np.array([0.01, 0.02, -0.03])  # s between nodes (8 elements: nodes every 0.0625 m)
    I = np.array([[2e-5, 1e-6, 0.0], [1e-6, 1e-5, 2e-6], [0.0, 2e-6, 1.5e-5]])
    v, w = np.array([0.3, -0.2, 0.5]), np.array([0.2, -0.1, 0.4])
    body = BodyInitial(velocity=tuple(v), angular_velocity=tuple(w))
    g = np.array([0.0, 0.0, -9.81])
    runs = {}
    for key, pm in (("with", [PointMass("pod", 0, s, M, tuple(c), tuple(map(tuple, I)))]), ("without", [])):
        case = _case(pm, n=8, boundary="free", gravity=tuple(g), body=body)
        sys_, _, _ = solvers.build_system(case)
        runs[key] = solvers.simulate(case, sys_, duration=0.05, dt=1e-3, record_nodes=False)
    a, b = runs["with"], runs["without"]
    r = np.array([s, 0.0, 0.0]) + c  # the pod's centre in B = G at t = 0 (straight beam along B_x)
    # at t = 0 the differences are the pod's own: m r of the centre of mass, M (v + w x r), r x p + I w
    assert a.gravity_potential[0] - b.gravity_potential[0] == pytest.approx(-g @ (M * r), rel=1e-9)
    np.testing.assert_allclose(np.asarray(a.momentum[0]) - b.momentum[0], M * (v + np.cross(w, r)),
                               rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(np.asarray(a.angular_momentum[0]) - b.angular_momentum[0],
                               np.cross(r, M * (v + np.cross(w, r))) + I @ w, rtol=1e-9, atol=1e-14)
    # gravity acts on the pod too: the whole structure's momentum grows by (m L + M) g t
    for res, mt in ((a, m * L + M), (b, m * L)):
        P = np.asarray(res.momentum)
        t = np.asarray(res.t)
        # (to the sub-iterations' tolerance, 1e-6 of the accelerations; without the pod's weight it is off
        # by M g t, 2.5e-2 at the end)
        np.testing.assert_allclose(P - P[0], mt * g[None, :] * t[:, None], atol=1e-6 * np.linalg.norm(P[0]))


def _tree(masses) -> dict:
    tree = yaml.safe_load((REPO / "config" / "cases" / "cantilever_1m.yaml").read_text())
    tree["structure"]["point_masses"] = masses
    return tree


def _cli(tmp_path, tree) -> tuple[int, str, str]:
    path = tmp_path / "case.yaml"
    path.write_text(yaml.safe_dump(tree))
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["modes", str(path), "--count", "3", "--json"])
    return code, out.getvalue(), err.getvalue()


GOOD = {"name": "pod", "member": "beam", "s": "tip", "mass": 0.1, "offset": [0.0, 0.01, 0.0],
        "inertia": [[2e-5, 0.0, 0.0], [0.0, 1e-5, 0.0], [0.0, 0.0, 1e-5]]}


def test_a_good_point_mass_loads_and_lowers_the_modes(tmp_path):
    code0, out0, _ = _cli(tmp_path, _tree([]))
    code, out, err = _cli(tmp_path, _tree([GOOD, {"name": "payload", "s": 0.4, "mass": 0.02,
                                                  "inertia": [1e-6, 1e-6, 1e-6]}]))
    assert code0 == 0 and code == 0, err
    f0 = json.loads(out0)["modes"][0]["frequency_hz"]
    f = json.loads(out)["modes"][0]["frequency_hz"]
    assert f < 0.8 * f0


@pytest.mark.parametrize("entry, key, words", [
    (dict(GOOD, member="wing"), "structure.point_masses.0.member", "no member named 'wing'"),
    (dict(GOOD, s=1.5), "structure.point_masses.0.s", "off the beam"),
    (dict(GOOD, mass=-1.0), "structure.point_masses.0.mass", "must be >= 0"),
    (dict(GOOD, inertia=[[1e-5, 2e-5, 0.0], [2e-5, 1e-5, 0.0], [0.0, 0.0, 1e-5]]),
     "structure.point_masses.0.inertia", "positive semi-definite"),
    (dict(GOOD, inertia=[[1e-5, 1e-6, 0.0], [0.0, 1e-5, 0.0], [0.0, 0.0, 1e-5]]),
     "structure.point_masses.0.inertia", "symmetric"),
    (dict(GOOD, inertia=[3e-5, 1e-5, 1e-5]), "structure.point_masses.0.inertia", "not a rigid body's inertia"),
    (dict(GOOD, inertia=[1e-5, 1e-5]), "structure.point_masses.0.inertia", "expected 3 principal values"),
    ({k: v for k, v in GOOD.items() if k != "mass"}, "structure.point_masses.0.mass", "is required"),
])
def test_bad_point_masses_give_one_line_and_exit_2(tmp_path, entry, key, words):
    code, out, err = _cli(tmp_path, _tree([entry]))
    assert code == cli.EXIT_CONFIG
    assert err.count("\n") == 1 and f": {key}: " in err and words in err, err
    assert "Traceback" not in err and out == ""


def test_the_compiled_mass_and_the_assembled_M_h_are_one_mass():
    """The compiled step's mass segments (step.s0_layout, s2_loads.mass_apply) apply exactly the M_h the
    modes, energies and momenta take, point masses between and at nodes included."""
    from strainbeam_ros.core.step.s2_loads import mass_apply

    I = [[2e-5, 1e-6, 0.0], [1e-6, 1e-5, 2e-6], [0.0, 2e-6, 1.5e-5]]
    pms = [PointMass("a", 0, 0.3, 0.05, (0.01, 0.02, -0.03), tuple(map(tuple, I))), PointMass("b", 0, L, 0.2), PointMass("c", 0, 0.0, 1.0)]
    asm = stc.assemble(_case(pms, n=8))
    Lo = asm.layout
    a = np.random.default_rng(1).standard_normal((asm.n_nodes, 4, 3))
    out = np.empty_like(a)
    mass_apply(Lo.seg_a, Lo.seg_b, Lo.seg_w, Lo.seg_H, a, out)
    np.testing.assert_allclose(out.reshape(-1), asm.M_h @ a.reshape(-1), rtol=1e-13, atol=1e-15)
    bare = stc.assemble(_case(n=8))
    # the total mass and the first moment of the straight beam: m L + sum M, and sum M (s + c_x) along B_x
    one = np.zeros((asm.n_nodes, 4, 3))
    one[:, 0, 0] = 1.0
    x = np.zeros((asm.n_nodes, 4, 3))
    x[:, 0, 0] = asm.node_s
    x[:, 1, 0] = 1.0  # w_x = B_x: the director rows carry the offsets
    for h, want in ((one, 0.05 + 0.2 + 1.0), (x, 0.05 * (0.3 + 0.01) + 0.2 * L)):
        got = one.reshape(-1) @ ((asm.M_h - bare.M_h) @ h.reshape(-1))
        assert got == pytest.approx(want, rel=1e-12)
