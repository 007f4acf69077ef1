"""A run imports what its case needs: a structural case no aerodynamics (strip model, inflow
matrices, scipy.signal's filters, scipy.special), no ROS; an aerodynamic case without turbulence
no scipy.signal (gusts import it only for Dryden turbulence); a bad case, the recorder and the
replay no solver."""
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


def _probe(*argv):
    """(exit code of the command, the modules it imported, its stderr)."""
    out = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    return res["code"], set(res["modules"]), out.stderr


def _modules(*argv):
    code, mods, err = _probe(*argv)
    assert code == 0, err
    return mods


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


def _imported_by(code):
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys, json; print(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_a_bad_case_is_answered_without_loading_the_solvers():
    # the one-line error of a wrong --set comes before the compiled step (numba, scipy) is imported
    code, mods, err = _probe("modes", "cantilever_1m", "--set", "no.such.key=1")
    assert code == 2 and "no: unknown key" in err, err
    for name in ("numba", "scipy.linalg", "strainbeam_ros.core.solvers", "strainbeam_ros.core.step"):
        assert name not in mods, name


def test_the_recorder_and_the_replay_node_load_no_solver():
    # they move messages and bytes: importing the physics cost each of their processes ~1.5 s
    for node in ("recorder_node", "replay_node"):
        mods = _imported_by(f"import strainbeam_ros.ros.{node}")
        for name in ("numba", "scipy.linalg", "strainbeam_ros.core.solvers"):
            assert name not in mods, (node, name)
