"""`strainbeam launch`: prints the graph, and SIGTERM stops every process it started."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from graph_helpers import domain as graph_domain


def _launch(*args):
    env = dict(os.environ, ROS_DOMAIN_ID=str(graph_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen([sys.executable, "-m", "strainbeam_ros.cli", "launch", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _all_gone(pids, timeout=10.0):
    """True once none of `pids` exists (a stopped child may take a moment to be reaped), False after timeout."""
    t_end = time.monotonic() + timeout
    while any(_alive(pid) for pid in pids):
        if time.monotonic() > t_end:
            return False
        time.sleep(0.02)  # polling the process table: a wait on the condition, not a fixed delay
    return True


def test_sigterm_stops_the_nodes_and_leaves_no_process():
    p = _launch("cantilever_1m", "--pace", "lockstep", "--duration", "100", "--set", "structure.elements=5")
    try:
        _check_graph_then_sigterm(p)
    finally:
        if p.poll() is None:  # a failed check must not leave the launcher (and its nodes) running
            p.send_signal(signal.SIGTERM)
            p.wait(timeout=30)


def _check_graph_then_sigterm(p):
    lines = []
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        lines.append(line)
        if line.startswith("topics:") or not line:
            break
    # the graph lists the solver node and its topics with types
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        lines.append(line)
        if "/strain_gauges" in line or "/rosout" in line or not line:
            break
    text = "".join(lines)
    assert "/strainbeam_solver" in text and "/beam/poses  [geometry_msgs/msg/PoseArray]" in text, text
    child = int(re.search(r"pid (\d+)", text).group(1))
    assert _alive(child)
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=30) == 0, p.stdout.read()
    assert _all_gone([child])


def test_a_bad_case_fails_before_any_process_starts():
    p = _launch("cantilever_1m", "--set", "structure.elements=0")
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 2 and "structure.elements" in out and "launched" not in out


def test_an_unwritable_record_folder_stops_the_run(tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the bag's parent folder should be")
    p = _launch("cantilever_1m", "--duration", "100", "--record", str(blocker / "bag"))
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 1, out
    assert "recorder exited with code" in out and "stopping the run" in out
    pids = [int(x) for x in re.findall(r"pid (\d+)", out)]
    assert len(pids) == 2  # recorder and solver
    assert _all_gone(pids)


def test_a_probe_that_does_not_close_does_not_keep_the_launcher_running():
    # the DDS teardown of the launcher's own participant made to hang: the run's result still comes back
    code = ("import sys, time; import strainbeam_ros.ros.launcher as L; from strainbeam_ros import cli; "
            "L.CLOSE_WINDOW_S = 2.0; L.Probe.close = lambda self: time.sleep(3600); "
            "sys.exit(cli.main(['launch', 'cantilever_1m', '--duration', '0.01', '--set', 'structure.elements=3']))")
    env = dict(os.environ, ROS_DOMAIN_ID=str(graph_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "stopped: exit codes [0]" in p.stdout, p.stdout
    warn = [l for l in p.stderr.splitlines() if "did not close" in l]
    assert len(warn) == 1 and warn[0].startswith("strainbeam: warning: launch:"), p.stderr


def test_controller_choice_picks_the_example_node_and_hands_the_hold_the_runs_case():
    from strainbeam_ros.cli import build_parser
    from strainbeam_ros.ros import launcher

    common = {"case": "hale_aircraft", "overrides": "['transient.initial=trim']"}
    assert launcher.controller_node(True, common) == ("controller", "strainbeam_ros.ros.controller_node", {})
    name, module, params = launcher.controller_node("attitude", common)
    assert module == "strainbeam_ros.ros.attitude_hold_node" and params == common and params is not common
    with pytest.raises(ValueError, match="unknown controller"):
        launcher.controller_node("pid", common)
    p = build_parser()
    assert p.parse_args(["launch", "hale_wing_flap", "--controller"]).controller == "strain"
    assert p.parse_args(["launch", "hale_aircraft", "--controller", "attitude"]).controller == "attitude"
    assert p.parse_args(["launch", "hale_wing_flap"]).controller is None


def test_a_cold_kernel_cache_is_compiled_once_before_the_nodes_start(monkeypatch, tmp_path):
    import io

    from strainbeam_ros.core import step
    from strainbeam_ros.core.step.warmup import warmup
    from strainbeam_ros.ros import launcher

    warmup()  # compiles or loads: the cache is then warm
    assert step.cache_is_warm()
    with monkeypatch.context() as m:  # the caller's own NUMBA_CACHE_DIR, if any, comes back afterwards
        m.setenv("NUMBA_CACHE_DIR", str(tmp_path))  # numba would look only here: nothing cached
        assert not step.cache_is_warm()
    out = io.StringIO()
    assert launcher.compile_kernels_once(out) and out.getvalue() == ""  # warm: nothing to do
    # cold (as the launcher sees it): the warm-up runs in its own process and says so; on the warm cache
    # underneath it only loads, and a stop asked meanwhile kills it
    monkeypatch.setattr(step, "cache_is_warm", lambda: False)
    assert launcher.compile_kernels_once(out)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("compiling the step kernels") and lines[1].startswith("compiled step kernels ready in")
    assert not launcher.compile_kernels_once(io.StringIO(), stop=lambda: True)
