"""`strainbeam trim`: the trim variables as JSON, and bad input in one line (exit 2 for usage and cases
that cannot be trimmed, 3 when the trim needs a control beyond its limits)."""
import json

import pytest

from strainbeam_ros.cli import main


def test_trim_json_reports_a_balanced_level_flight(capsys):
    assert main(["trim", "hale_aircraft", "--speed", "25", "--rigid", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rigid"] and out["stiffness_factor"] == 1e4 and out["speed"] == 25.0
    W = out["weight"]
    assert out["lift"] + out["thrust_force_G"][2] == pytest.approx(W, rel=1e-9)
    assert out["thrust_force_G"][1] == pytest.approx(out["drag"], rel=1e-7)
    assert out["root_aoa_deg"] == pytest.approx(out["pitch_deg"])  # the wing has no root incidence
    assert out["deflections"]["elevator_left"] == pytest.approx(-out["deflections"]["elevator_right"])
    assert out["residual"] < 1e-9 and len(out["tip_displacement"]) == 3


@pytest.mark.parametrize("argv, code, text", [
    (["trim", "hale_aircraft", "--speed", "-1"], 2, "argument --speed: must be a positive speed"),
    (["trim", "hale_aircraft", "--speed", "nan"], 2, "argument --speed: must be a positive speed"),
    (["trim", "hale_aircraft", "--speed", "fast"], 2, "argument --speed: expected a speed in m/s"),
    (["trim", "hale_aircraft", "--elevator", "canard"], 2, "no control surface named 'canard'"),
    (["trim", "hale_wing_aero"], 2, "trim needs a free-flying structure"),
    (["trim", "hale_aircraft", "--speed", "12"], 3, "beyond its limits"),
])
def test_bad_trim_input_is_one_line(capsys, argv, code, text):
    assert main(argv) == code
    err = capsys.readouterr().err
    assert text in err and err.count("\n") == 1 and "Traceback" not in err


def test_simulate_from_the_trim_state_holds_it(capsys):
    # transient.initial: trim flies the case with the trim's elevator and thrust from the trim's state
    argv = ["simulate", "hale_aircraft", "--set", "transient.initial=trim", "--aero", "embedded", "--duration", "0.2",
            "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps"] == 20, out["status"]
    tip = out["tip_displacement"]
    v = out["body_velocity"]
    assert tip[0][2] > 1.0  # the trimmed wing is bent up by metres
    assert max(abs(a - b) for a, b in zip(tip[0], tip[-1])) < 1e-6 * tip[0][2]
    assert max(abs(a - b) for a, b in zip(v[0], v[-1])) < 1e-6 * 25.0
