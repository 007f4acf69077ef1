"""`strainbeam launch` says how far the run is (a progress line) and serves Foxglove on request."""
import os
import re
import subprocess
import sys

from graph_helpers import domain as graph_domain

LINE = re.compile(r"^t = ([0-9.]+) of 3 s  RTF ([0-9.]+)  step ([0-9]+)  bag ([0-9.]+) MB$")


def test_launch_prints_progress_lines_and_starts_the_foxglove_bridge_on_loopback(tmp_path):
    env = dict(os.environ, ROS_DOMAIN_ID=str(graph_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    # realtime: the run lasts its 3 s of wall time, so lines come while it runs (not a terminal: plain lines);
    # dt = 10 ms: at the case's 1 ms every topic 1000 times a second into a recorder and a bridge kept a
    # loaded machine at a third of real time
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "launch", "cantilever_1m", "--pace", "realtime",
                        "--duration", "3", "--progress", "0.2", "--foxglove", "0", "--record", str(tmp_path / "bag"),
                        "--set", "structure.elements=4", "--set", "transient.dt=0.01"], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    assert "foxglove_bridge (pid" in r.stdout.splitlines()[0]
    assert re.search(r"ws://127\.0\.0\.1:[0-9]+", r.stdout + r.stderr)  # loopback by default
    got = [LINE.match(x) for x in r.stdout.splitlines()]
    got = [(float(m.group(1)), int(m.group(3)), float(m.group(4))) for m in got if m]
    assert len(got) >= 2, r.stdout
    times = [t for t, _, _ in got]
    assert times == sorted(times) and times[-1] <= 3.0 + 1e-9
    steps = [k for _, k, _ in got]
    assert all(k == round(t / 1e-2) for t, k, _ in got)  # the step is the sim time over dt = 10 ms
    assert steps[-1] > 0 and got[-1][2] > 0  # the bag grows while the run goes
