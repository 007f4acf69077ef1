"""A run imports what its case needs: a structural case no aerodynamics (strip model, inflow
matrices, scipy.signal's filters, scipy.special), no ROS; an aerodynamic case without turbulence
no scipy.signal (gusts import it only for Dryden turbulence)."""
import json
import subprocess
import sys

PROBE = r"""
import io, json, sys, contextlib
from strainbeam_ros import cli
with contextlib.redirect_stdout(io.StringIO()):
    code = cli.main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""


def _modules(*argv):
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["code"] == 0
    return set(res["modules"])


def test_a_structural_run_imports_no_aerodynamics_and_no_ros():
    mods = _modules("simulate", "cantilever_1m", "--duration", "0.002", "--json")
    for name in ("scipy.signal", "scipy.special", "strainbeam_ros.core.aero.strips",
                 "strainbeam_ros.core.aero.peters", "strainbeam_ros.core.aero.gusts", "rclpy",
                 "strainbeam_ros.io.bag"):  # no --out: no bag library
        assert name not in mods, name


def test_an_aerodynamic_run_without_turbulence_imports_no_signal_filters():
    mods = _modules("static", "hale_wing_aero", "--json")
    assert "strainbeam_ros.core.aero.strips" in mods
    assert "scipy.signal" not in mods
