"""Sweep specs: grids, lists and seeded draws over case keys through --set; the resolved case each point
carries; the point hash; one-line errors; the shipped specs.  No cluster."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import yaml
from sweep_helpers import write_spec

from strainbeam_ros.core.aero.atmosphere import isa_density
from strainbeam_ros.config import ConfigError, load_case, load_tree, resolve_case_path
from strainbeam_ros.io.case_data import case_from_yaml
from strainbeam_ros.sweep.spec import SpecError, load_spec


def test_grid_times_list_with_degrees_and_the_resolved_case(tmp_path):
    spec = load_spec(write_spec(tmp_path / "s.yaml", """
case: hale_wing_aero
set: [aero.altitude=18000.0]
run: {kind: static}
parameters:
  - key: structure.members.0.root.pitch
    units: deg
    range: {start: 1.0, stop: 3.0, num: 3}
  - key: aero.speed
    values: [20.0, 25.0]
"""))
    assert len(spec.points) == 6
    pitch = [p.params["structure.members.0.root.pitch"] for p in spec.points]
    speed = [p.params["aero.speed"] for p in spec.points]
    assert pitch == [math.radians(d) for d in (1, 1, 2, 2, 3, 3)]  # first parameter slowest
    assert speed == [20.0, 25.0] * 3
    for p in spec.points:  # the case a worker gets is the base case with exactly these values
        c = case_from_yaml(p.case_yaml, "point")
        assert c.structure.members[0].pitch == p.params["structure.members.0.root.pitch"]
        assert c.aero.speed == p.params["aero.speed"]
        assert c.aero.density == isa_density(18000.0)
    assert len({p.hash for p in spec.points}) == 6


def test_a_point_equal_to_the_case_is_the_case_and_the_hash_sees_kind_and_options(tmp_path):
    # 2 deg is the shipped case's own root pitch: the resolved text and hash equal the bare case's
    a = load_spec(write_spec(tmp_path / "a.yaml", """
case: hale_wing_aero
run: {kind: flutter, about: deformed, speeds: [21, 22, 23]}
parameters: [{key: structure.members.0.root.pitch, units: deg, values: [2.0]}]
"""))
    b = load_spec(write_spec(tmp_path / "b.yaml", """
case: hale_wing_aero
run: {kind: flutter, about: deformed, speeds: [21, 22, 23]}
"""))
    assert a.points[0].hash == b.points[0].hash
    assert yaml.safe_load(a.points[0].case_yaml) == load_tree(resolve_case_path("hale_wing_aero"))
    c = load_spec(write_spec(tmp_path / "c.yaml", """
case: hale_wing_aero
run: {kind: flutter, about: deformed, speeds: [21, 22, 24]}
"""))
    d = load_spec(write_spec(tmp_path / "d.yaml", "case: hale_wing_aero\nrun: {kind: static}\n"))
    assert len({b.points[0].hash, c.points[0].hash, d.points[0].hash}) == 3


def test_random_draws_are_reproducible_from_their_seed_and_groups_zip(tmp_path):
    text = """
case: hale_wing_aero
run: {kind: static}
parameters:
  - key: aero.turbulence.seed
    group: record
    random: {seed: %d, count: 5, integers: [0, 1000]}
  - key: structure.sections.wing.stiffness.torsion
    group: record
    random: {seed: 7, count: 5, normal: [1.0e4, 500.0]}
"""
    s1 = load_spec(write_spec(tmp_path / "r1.yaml", text % 11))
    s2 = load_spec(write_spec(tmp_path / "r2.yaml", text % 11))
    s3 = load_spec(write_spec(tmp_path / "r3.yaml", text % 12))
    assert len(s1.points) == 5  # zipped, not crossed
    seeds = [p.params["aero.turbulence.seed"] for p in s1.points]
    assert seeds == list(np.random.default_rng(11).integers(0, 1000, size=5))
    assert seeds == [p.params["aero.turbulence.seed"] for p in s2.points]
    assert seeds != [p.params["aero.turbulence.seed"] for p in s3.points]
    gj = [p.params["structure.sections.wing.stiffness.torsion"] for p in s1.points]
    assert gj == list(np.random.default_rng(7).normal(1.0e4, 500.0, size=5))
    assert [case_from_yaml(p.case_yaml, "p").aero.turbulence.seed for p in s1.points] == seeds


@pytest.mark.parametrize("text, where", [
    ("case: cantilever_1m\nrun: {kind: trim}\n", "run.kind: trim runs are not available yet"),
    ("case: cantilever_1m\nrun: {kind: wobble}\n", "run.kind: expected one of modes, static, flutter, simulate"),
    ("case: cantilever_1m\nrun: {kind: modes, count: 0}\n", "run.count: must be positive"),
    ("case: cantilever_1m\nrun: {kind: modes}\nparameters: [{key: structure.elements, values: []}]\n",
     "parameters.0.values: expected a non-empty list"),
    ("case: cantilever_1m\nrun: {kind: modes}\nparameters: [{key: aero.speed, random: {seed: 1, count: 2}}]\n",
     "parameters.0.random: needs exactly one of"),
    ("case: cantilever_1m\nrun: {kind: modes}\nsweeps: 3\n", "sweeps: unknown key"),
])
def test_spec_errors_name_the_key(tmp_path, text, where):
    f = write_spec(tmp_path / "bad.yaml", text)
    with pytest.raises(SpecError) as e:
        load_spec(f)
    assert str(e.value).startswith(f"{f}: ") and where in str(e.value)


def test_a_bad_case_key_or_value_is_reported_before_anything_runs(tmp_path):
    f = write_spec(tmp_path / "k.yaml", "case: cantilever_1m\nrun: {kind: modes}\n"
                                        "parameters: [{key: structure.members.0.stiff, values: [1]}]\n")
    with pytest.raises(ConfigError) as e:
        load_spec(f)
    assert e.value.key == "structure.members.0.stiff" and "unknown key" in str(e.value)
    f = write_spec(tmp_path / "v.yaml", "case: cantilever_1m\nrun: {kind: modes}\n"
                                        "parameters: [{key: structure.members.0.elements, values: [10, 0]}]\n")
    with pytest.raises(ConfigError) as e:
        load_spec(f)
    assert e.value.key == "structure.members.0.elements" and "point 1" in str(e.value)


def test_cli_spec_error_is_one_line_exit_2(tmp_path):
    f = write_spec(tmp_path / "bad.yaml", "case: cantilever_1m\nrun: {kind: trim}\n")
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "sweep", str(f)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"strainbeam: error: sweep: {f}: run.kind: trim runs are not "
                                             f"available yet"]


def test_shipped_flutter_spec_is_0_to_5_deg_about_the_deformed_state(repo_root):
    spec = load_spec(repo_root / "config/sweeps/hale_flutter_vs_pitch.yaml")
    assert spec.kind == "flutter" and spec.options["about"] == "deformed"
    pitch = [p.params["structure.members.0.root.pitch"] for p in spec.points]
    assert pitch == [math.radians(d) for d in range(6)]
    two = [p for p in spec.points if p.params["structure.members.0.root.pitch"] == math.radians(2)]
    assert len(two) == 1
    assert yaml.safe_load(two[0].case_yaml) == load_tree(resolve_case_path("hale_wing_aero"))  # the shipped case
    s = spec.options["speeds"]
    assert s[0] < 23.3 < s[-1] and s[0] < 32.2 < s[-1]  # the paper's 2 deg and linear (0 deg) flutter


def test_shipped_gust_campaign_is_64_dryden_records_below_flutter(repo_root):
    spec = load_spec(repo_root / "config/sweeps/hale_gust_campaign.yaml")
    assert spec.kind == "simulate" and len(spec.points) == 64
    cases = [case_from_yaml(p.case_yaml, "p") for p in spec.points]
    assert {c.aero.speed for c in cases} == {22.0}  # below the 23.4 m/s nonlinear flutter at 2 deg
    assert all(c.aero.turbulence.sigma > 0 for c in cases)
    assert len({c.aero.turbulence.seed for c in cases}) == 64
    assert "root_bending" in {g.name for g in cases[0].gauges} and "gauges" in spec.options["outputs"]
    json.dumps(spec.options)  # the options travel with every task
