"""Connected members in the case file: root.member / root.s / root.orientation (three forms of one rotation),
and each mistake as one line naming its key (load_case), exit code 2 from the CLI."""
from __future__ import annotations

import copy
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from strainbeam_ros.config import ConfigError, load_case
from strainbeam_ros.core import structure as stc


@pytest.fixture
def elbow_tree(repo_root) -> dict:
    return yaml.safe_load((repo_root / "config/cases/elbow_frame.yaml").read_text())


def _load(tmp_path, tree):
    p = tmp_path / "case.yaml"
    p.write_text(yaml.safe_dump(tree, sort_keys=False))
    return load_case(p)


def _error(tmp_path, tree) -> ConfigError:
    with pytest.raises(ConfigError) as e:
        _load(tmp_path, tree)
    assert "\n" not in str(e.value)
    return e.value


def _leg2_frame(case):
    asm = stc.assemble(case)
    return stc.kinematics(asm, np.zeros(asm.n_eps)).G[asm.node_offsets[1]]


@pytest.mark.parametrize("orientation", [
    {"euler": [0.3, -0.4, 1.1]},
    {"quaternion": None},  # filled in: the same rotation as [x, y, z, w]
    {"axis_angle": None},  # filled in: the same rotation about its axis
])
def test_three_forms_of_the_joint_rotation_give_the_same_frame(tmp_path, elbow_tree, orientation):
    yaw, pitch, roll = 0.3, -0.4, 1.1
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    Ry = np.array([[np.cos(pitch), 0, np.sin(pitch)], [0, 1, 0], [-np.sin(pitch), 0, np.cos(pitch)]])
    Rx = np.array([[1, 0, 0], [0, np.cos(roll), -np.sin(roll)], [0, np.sin(roll), np.cos(roll)]])
    R = Rz @ Ry @ Rx  # intrinsic z-y'-x''
    angle = np.arccos((np.trace(R) - 1) / 2)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * np.sin(angle))
    if "quaternion" in orientation:
        orientation = {"quaternion": [float(c) for c in np.concatenate([np.sin(angle / 2) * axis, [np.cos(angle / 2)]])]}
    if "axis_angle" in orientation:
        orientation = {"axis_angle": {"axis": [float(c) * 3 for c in axis], "angle": float(angle)}}
    tree = copy.deepcopy(elbow_tree)
    tree["structure"]["members"][1]["root"]["orientation"] = orientation
    tree["structure"]["members"][1]["root"]["position"] = [0.1, 0.2, -0.3]
    G = _leg2_frame(_load(tmp_path, tree))
    np.testing.assert_allclose(G[:3, :3], R, atol=1e-12)  # leg1 is straight along B_x: its w is B
    np.testing.assert_allclose(G[:3, 3], [10.1, 0.2, -0.3], atol=1e-12)


def test_a_joint_inside_the_parent_and_a_quaternion_within_1e6_of_unit(tmp_path, elbow_tree):
    tree = copy.deepcopy(elbow_tree)
    r = tree["structure"]["members"][1]["root"]
    r["s"] = 5.0  # element end of leg1 (20 elements of 0.5 m)
    r["orientation"] = {"quaternion": [0.0, 0.0, 0.0, 1.0 + 5e-7]}
    c = _load(tmp_path, tree)
    assert c.structure.members[1].parent_s == 5.0
    assert c.structure.members[1].orientation == (0.0, 0.0, 0.0, 1.0)
    G = np.eye(4)
    G[0, 3] = 5.0
    np.testing.assert_allclose(_leg2_frame(c), G, atol=1e-14)


def _mistakes():
    def at(i, key, value):
        def f(tree):
            tree["structure"]["members"][i]["root"][key] = value
        return f

    def cycle(tree):
        tree["structure"]["members"][0]["root"] = {"member": "leg2"}

    def order(tree):
        m = tree["structure"]["members"]
        m.reverse()
        tree["structure"]["members"] = m

    def self_hung(tree):
        tree["structure"]["members"][1]["root"]["member"] = "leg2"

    yield "unknown parent", at(1, "member", "leg9"), "structure.members.1.root.member", "no member named 'leg9'"
    yield "cycle", cycle, "structure.members.0.root.member", "cycle (leg1 -> leg2 -> leg1)"
    yield "hung from itself", self_hung, "structure.members.1.root.member", "cycle (leg2 -> leg2)"
    yield "parent listed after", order, "structure.members.0.root.member", "must be listed before"
    yield "beyond the parent", at(1, "s", 10.5), "structure.members.1.root.s", "off the beam"
    yield "not an element end", at(1, "s", 2.2), "structure.members.1.root.s", "not an element end of member 'leg1'"
    yield ("two forms", at(1, "orientation", {"euler": [0, 0, 1], "quaternion": [0, 0, 0, 1]}),
           "structure.members.1.root.orientation", "exactly one of quaternion, euler or axis_angle")
    yield ("not a unit quaternion", at(1, "orientation", {"quaternion": [0, 0, 0.1, 1]}),
           "structure.members.1.root.orientation.quaternion", "unit quaternion [x, y, z, w]")
    yield ("zero axis", at(1, "orientation", {"axis_angle": {"axis": [0, 0, 0], "angle": 1.0}}),
           "structure.members.1.root.orientation.axis_angle.axis", "must not be zero")
    yield ("no angle", at(1, "orientation", {"axis_angle": {"axis": [0, 0, 1]}}),
           "structure.members.1.root.orientation.axis_angle.angle", "is required")
    yield "sweep on a hung member", at(1, "sweep", 0.1), "structure.members.1.root.sweep", "hung from the body only"
    yield "s without a parent", at(0, "s", 1.0), "structure.members.0.root.s", "needs structure.members.0.root.member"


@pytest.mark.parametrize("what, edit, key, text", list(_mistakes()), ids=[m[0] for m in _mistakes()])
def test_each_mistake_is_one_line_naming_its_key(tmp_path, elbow_tree, what, edit, key, text):
    tree = copy.deepcopy(elbow_tree)
    tree["structure"]["members"][0].setdefault("root", {})
    edit(tree)
    e = _error(tmp_path, tree)
    assert e.key == key, str(e)
    assert text in str(e), str(e)


def test_the_cli_reports_a_bad_joint_in_one_line_with_exit_code_2(tmp_path, repo_root, elbow_tree):
    tree = copy.deepcopy(elbow_tree)
    tree["structure"]["members"][1]["root"]["member"] = "leg9"
    p = tmp_path / "case.yaml"
    p.write_text(yaml.safe_dump(tree, sort_keys=False))
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "modes", str(p), "--json"], cwd=repo_root,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert r.stdout == "" and "Traceback" not in r.stderr
    assert len(r.stderr.splitlines()) == 1 and "structure.members.1.root.member" in r.stderr


def test_modes_of_the_free_elbow_report_six_rigid_body_roots_at_zero(repo_root):
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "modes", "elbow_frame", "--set",
                        "structure.boundary=free", "--count", "3", "--json"], cwd=repo_root,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    f1 = out["modes"][0]["frequency_hz"]
    assert len(out["rigid_body_hz"]) == 6 and f1 > 0.1
    # zero to the eigensolver's round-off: |lambda| below 1e-7 of the first elastic root's (measured 7e-9)
    assert max(abs(f) for f in out["rigid_body_hz"]) < 3e-4 * f1, out
