"""The aeroelastic face of the CLI: flutter, static/simulate with aero, and bad aero input."""
from __future__ import annotations

import pytest

from test_cli import ok_json, one_error_line, run_cli


@pytest.mark.parametrize("override,key", [
    ("aero.control_surfaces=[{name: ail, s_start: 10.0, s_end: 17.0, hinge: 0.75}]", "aero.control_surfaces.0.s_end"),
    ("aero.control_surfaces=[{name: ail, s_start: 8.0, s_end: 16.0, hinge: 1.2}]", "aero.control_surfaces.0.hinge"),
    ("aero.control_surfaces=[{name: ail, s_start: 8.0, s_end: 16.0, hinge: 0.0}]", "aero.control_surfaces.0.hinge"),
    ("aero.speed=0.0", "aero.speed"),
    ("aero.speed=-3.0", "aero.speed"),
])
def test_bad_aero_input_is_one_line_naming_the_key(repo_root, override, key):
    r = run_cli(repo_root, "static", "hale_wing_aero", "--set", override)
    line = one_error_line(r, 2)
    assert "hale_wing_aero.yaml" in line and key in line


def test_negative_density_is_rejected(repo_root):
    r = run_cli(repo_root, "static", "hale_wing_aero", "--set", "aero.altitude=null", "--set", "aero.density=-0.1")
    line = one_error_line(r, 2)
    assert "aero.density" in line


def test_flutter_json(repo_root):
    out = ok_json(run_cli(repo_root, "flutter", "hale_wing_aero", "--set", "structure.members.0.root.pitch=0.0",
                          "--speeds", "31:34:4", "--json"))
    assert out["flutter_speed_m_s"] == pytest.approx(32.2, rel=0.02)
    assert out["flutter_frequency_hz"] == pytest.approx(3.60, rel=0.02)
    assert len(out["sweep"]) == 4 and out["sweep"][0]["roots"]


def test_flutter_without_aero_is_an_error(repo_root):
    one_error_line(run_cli(repo_root, "flutter", "cantilever_1m"), 2)


def test_static_and_simulate_include_aero(repo_root):
    st = ok_json(run_cli(repo_root, "static", "hale_wing_aero", "--json"))
    # 25 m/s, 2 deg: the static aeroelastic tip of README / docs (4.4125 m up, a quarter of the span)
    assert st["tip"]["displacement"][2] == pytest.approx(4.4125, rel=0.005)
    sim = ok_json(run_cli(repo_root, "simulate", "hale_wing_aero", "--duration", "0.05", "--json"))
    assert sim["steps"] == 5 and len(sim["tip_velocity"]) == 6
    # starts from the static aeroelastic state
    assert sim["tip_displacement"][0][2] == pytest.approx(st["tip"]["displacement"][2], rel=1e-6)
