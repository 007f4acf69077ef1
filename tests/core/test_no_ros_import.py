"""The numerical core must import no ROS, recording or viewing module (numpy, scipy and numba only)."""
import ast
import pathlib
import subprocess
import sys

CORE = pathlib.Path(__file__).resolve().parents[2] / "strainbeam_ros" / "core"
FORBIDDEN = ("rclpy", "rosidl", "std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "rosgraph_msgs",
             "builtin_interfaces", "mcap", "mcap_ros2", "rerun", "strainbeam_msgs", "yaml")


def test_core_sources_import_only_numpy_scipy_and_core():
    for path in CORE.rglob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative import: must stay inside core
                    continue
                names = [node.module]
            else:
                continue
            for name in names:
                root = name.split(".")[0]
                assert root not in FORBIDDEN, f"{path.name} imports {name}"
                assert root in ("numpy", "scipy", "numba", "__future__", "dataclasses", "typing", "time", "math",
                                "collections", "functools", "itertools", "hashlib", "os", "pathlib"),\
                   f"{path.name} imports {name}"


def test_importing_core_loads_no_ros_module():
    # numba reads an optional .numba_config.yaml, so it loads PyYAML itself: what numba loads is its own
    code = (
        "import sys, importlib, pkgutil\n"
        "import numba\n"
        "before = set(sys.modules)\n"
        "import strainbeam_ros.core as c\n"
        "for m in pkgutil.walk_packages(c.__path__, 'strainbeam_ros.core.'): importlib.import_module(m.name)\n"
        f"bad = [m for m in set(sys.modules) - before if m.split('.')[0] in {FORBIDDEN!r}]\n"
        f"bad += [m for m in before if m.split('.')[0] in {FORBIDDEN!r} and m.split('.')[0] != 'yaml']\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
