"""Real-time scheduling of the paced loop (ros/pacing.realtime_scheduling): every thread of the process
under SCHED_FIFO and back, refused in one line without the privilege, and the solver node under it only
while it paces in real time (its /diagnostics say which)."""
import os
import subprocess
import sys
import textwrap
import time

import pytest

from graph_helpers import domain as graph_domain
from ros_required import require_ros

from strainbeam_ros.ros import pacing

# each thread's (rt_priority, policy): fields 40 and 41 of /proc/<pid>/task/<tid>/stat
PROBE = textwrap.dedent("""
    import os, sys, threading
    from strainbeam_ros.ros import pacing

    def sched():
        out = []
        for tid in sorted(os.listdir("/proc/self/task")):
            with open(f"/proc/self/task/{tid}/stat") as f:
                rest = f.read().rsplit(")", 1)[1].split()
            out.append((int(rest[37]), int(rest[38])))
        return out

    stop = threading.Event()
    early = threading.Thread(target=stop.wait)  # a thread made before the call (as DDS's are)
    early.start()
    if len(sys.argv) > 2:
        os.setuid(int(sys.argv[2]))
    print("why", pacing.realtime_scheduling(int(sys.argv[1])))
    late = threading.Thread(target=stop.wait)  # and one after it
    late.start()
    print("threads", sched())
    print("name", pacing.scheduler_name())
    print("off", pacing.realtime_scheduling(0), sched())
    stop.set()
""")


def _probe(*args):
    out = subprocess.run([sys.executable, "-c", PROBE, *map(str, args)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return {line.split(" ", 1)[0]: line.split(" ", 1)[1] for line in out.stdout.splitlines()}


def _privileged() -> bool:
    return os.geteuid() == 0


def test_every_thread_runs_under_sched_fifo_and_goes_back_to_the_normal_policy():
    r = _probe(17)
    if not _privileged():  # no CAP_SYS_NICE here: the one-line refusal, nothing changed
        assert "not permitted" in r["why"] and r["name"] == "other"
        return
    assert r["why"] == "None"
    threads = eval(r["threads"])
    assert len(threads) == 3 and all(t == (17, os.SCHED_FIFO) for t in threads)  # main, early and late
    assert r["name"] == "fifo 17"
    off = r["off"]
    assert off.startswith("None") and all(t == (0, os.SCHED_OTHER) for t in eval(off[len("None"):]))


def test_without_the_privilege_it_is_refused_in_one_line_and_nothing_changes():
    if not _privileged():
        pytest.skip("covered by the first test on an unprivileged account")
    r = _probe(17, 65534)  # as nobody: no CAP_SYS_NICE
    assert "SCHED_FIFO priority 17 not permitted" in r["why"] and "\n" not in r["why"]
    assert all(t == (0, os.SCHED_OTHER) for t in eval(r["threads"]))
    assert r["name"] == "other"


def test_priorities_outside_1_to_98_are_refused():
    for bad in (-1, 99, 1000):
        with pytest.raises(ValueError, match="0 \\(off\\) to 98"):
            pacing.realtime_scheduling(bad)


def _final_diagnostics(pace: str, priority: int) -> dict:
    rclpy = require_ros()
    from diagnostic_msgs.msg import DiagnosticArray

    dom = graph_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([sys.executable, "-m", "strainbeam_ros.ros.solver_node", "--ros-args",
                             "-p", "case:=cantilever_1m", "-p", "duration:=0.05", "-p", f"pace:={pace}",
                             "-p", f"realtime_priority:={priority}", "-p", "wait_for_subscribers:=1"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom)
    diags = []
    try:
        from geometry_msgs.msg import PoseArray

        node = rclpy.create_node("probe", context=ctx)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 100)
        node.create_subscription(PoseArray, "beam/poses", lambda m: None, 100)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + 120
        while time.monotonic() < end and not any(d.status[0].message == "finished" for d in diags):
            ex.spin_once(timeout_sec=0.05)
    finally:
        rclpy.shutdown(context=ctx)
        out = proc.communicate(timeout=60)[0]
    assert proc.returncode == 0, out
    final = [d for d in diags if d.status[0].message == "finished"]
    assert final, out
    return {k.key: k.value for k in final[-1].status[0].values}


def test_the_solver_paces_in_real_time_under_sched_fifo_and_says_so_on_diagnostics():
    kv = _final_diagnostics("realtime", 23)
    assert kv["pace"] == "realtime"
    assert kv["scheduler"] == ("fifo 23" if _privileged() else "other")
    assert int(kv["paced_steps"]) == 50


def test_at_pace_fast_the_priority_is_not_taken():
    # a solver running flat out under SCHED_FIFO would keep a core from every other job
    kv = _final_diagnostics("fast", 23)
    assert kv["pace"] == "fast" and kv["scheduler"] == "other"
