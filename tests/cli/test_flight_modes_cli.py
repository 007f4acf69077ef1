"""`strainbeam modes CASE --trim`: the free aircraft's roots about level flight, flight-dynamic ones
labelled, as JSON and text; options that do not apply are one line (exit 2)."""
import json

import numpy as np
import pytest

from strainbeam_ros.cli import main


def test_modes_trim_json_labels_the_flight_dynamic_roots(capsys):
    assert main(["modes", "hale_aircraft", "--trim", "--rigid", "--json", "--count", "4"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rigid"] and out["speed_m_s"] == 25.0
    by = {r["mode"]: r for r in out["flight_roots"]}
    for name in ("phugoid", "short period", "Dutch roll", "roll subsidence", "spiral", "heading"):
        assert name in by, name
    ph = by["phugoid"]
    # the phugoid: a period of 20 s, ten times slower than the short period
    assert 0.0 < ph["frequency_hz"] < 0.1 and abs(complex(ph["real"], ph["imag"])) < 0.1 * max(
        abs(complex(r["real"], r["imag"])) for r in out["flight_roots"] if r["mode"] == "short period")
    assert by["phugoid"]["longitudinal"] > 0.999 and by["Dutch roll"]["longitudinal"] < 1e-3
    # stiffened 1e4 times, no aeroelastic root is left below the 50 Hz band
    assert out["aeroelastic_roots"] == [] and out["inflow_roots"] > 0
    assert out["states"] == 2 * 208 + 6 + 282 + 3


def test_modes_trim_text_lists_the_flexible_aircrafts_aeroelastic_roots_too(capsys):
    assert main(["modes", "hale_aircraft", "--trim", "--count", "2"]) == 0
    text = capsys.readouterr().out
    assert "flight-dynamic roots" in text and "phugoid" in text and "Dutch roll" in text
    rows = text.split("least damped below 50 Hz:\n")[1].splitlines()[:2]
    assert all("torsion" in r or "bending" in r for r in rows), rows


@pytest.mark.parametrize("argv, text", [
    (["modes", "hale_aircraft", "--speed", "25"], "--speed and --rigid apply to modes --trim only"),
    (["modes", "hale_aircraft", "--trim", "--about", "deformed"], "--about does not apply to modes --trim"),
    (["modes", "hale_wing_aero", "--trim"], "trim needs a free-flying structure"),
    (["flutter", "hale_aircraft"], "strainbeam modes hale_aircraft --trim"),
])
def test_bad_modes_trim_input_is_one_line(capsys, argv, text):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert text in err and err.count("\n") == 1 and "Traceback" not in err
