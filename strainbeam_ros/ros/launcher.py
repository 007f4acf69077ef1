"""`strainbeam launch`: start the service's nodes as processes, print the graph, stop them cleanly.

ros2 launch is not available from PyPI; this is the small part of it the project needs:
each node runs in its own process group; SIGINT/SIGTERM (or the end of the run) stops
them with SIGINT, then SIGTERM, then SIGKILL after grace periods, and waits for every
one, so no process is left behind.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time


def _node_cmd(module: str, params: dict) -> list[str]:
    cmd = [sys.executable, "-m", module, "--ros-args"]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={v}"]
    return cmd


def graph_lines(timeout: float = 30.0, expect_nodes: int = 1) -> list[str]:
    """Nodes and topics (with types) seen on the graph, via a short-lived probe node; waits (at most
    `timeout`) for the nodes and for the solver's topics, since start-up takes seconds on a busy machine."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        probe = rclpy.create_node("strainbeam_launch_probe", context=ctx)
        deadline = time.monotonic() + timeout
        names = []
        while time.monotonic() < deadline:
            names = [n for n in probe.get_node_names_and_namespaces() if n[0] != probe.get_name()]
            seen = {t for t, _ in probe.get_topic_names_and_types()}
            if len(names) >= expect_nodes and any(t.endswith("/beam/poses") for t in seen):
                time.sleep(0.5)  # the last publishers of a node appear just after its first
                break
            time.sleep(0.1)
        topics = probe.get_topic_names_and_types()
        out = ["nodes:"] + [f"  {ns.rstrip('/')}/{n}" for n, ns in sorted(names)]
        out += ["topics:"] + [f"  {t}  [{', '.join(ty)}]" for t, ty in sorted(topics)]
        probe.destroy_node()
        return out
    finally:
        rclpy.shutdown(context=ctx)


def _has_aero(case: str, overrides) -> bool:
    from ..config import load_case, resolve_case_path

    return load_case(resolve_case_path(case), list(overrides)).aero is not None


def stop(procs, grace: float = 5.0) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in procs if p.poll() is None]
        if not alive:
            return
        for p in alive:
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace
        while time.monotonic() < deadline and any(p.poll() is None for p in alive):
            time.sleep(0.05)


def launch(case: str, pace: str = "fast", duration: float = 0.0, overrides=(), rate: float = 1.0,
           out=sys.stdout, aero: str = "node", controller: bool = False, record: str | None = None,
           viz: bool = False, extra_nodes=()) -> int:
    """Start the nodes of a case; `extra_nodes` are (name, module, params) started as well."""
    params = {"case": case, "pace": pace, "duration": float(duration), "rate": float(rate), "aero_mode": aero}
    common = {"case": case}
    if overrides:
        params["overrides"] = common["overrides"] = "[" + ",".join(repr(o) for o in overrides) + "]"
    nodes = []
    if record:
        # the solver <-> aero node protocol (several messages per step) is not part of the run's record
        nodes.append(("recorder", "strainbeam_ros.ros.recorder_node", {
            "output": record, "exclude": "[/rosout,/parameter_events,/aero/motion,/aero/loads]", **common}))
        params["wait_for_all_topics"] = True  # the bag starts with the initial state
    if viz:
        nodes.append(("rerun_bridge", "strainbeam_ros.ros.rerun_bridge", dict(common)))
    if controller:
        params["lockstep_trigger"] = "command"
        nodes.append(("controller", "strainbeam_ros.ros.controller_node", {}))
    if aero == "node" and _has_aero(case, overrides):
        nodes.append(("aero_node", "strainbeam_ros.ros.aero_node", common))
    nodes.extend(extra_nodes)
    nodes.append(("solver_node", "strainbeam_ros.ros.solver_node", params))
    procs = []
    for name, module, prm in nodes:
        procs.append(subprocess.Popen(_node_cmd(module, prm), start_new_session=True))
    names = [n for n, _, _ in nodes]
    stopping = {"sig": None}

    def on_signal(signum, frame):
        stopping["sig"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        print("launched: " + ", ".join(f"{n} (pid {p.pid})" for n, p in zip(names, procs)) + f"; pace {pace}",
              file=out, flush=True)
        # the solver brings a second node (its aero link) when the aero node runs
        for line in graph_lines(expect_nodes=len(procs) + ("aero_node" in names)):
            print(line, file=out, flush=True)
        # the run is over when the solver ends (the other nodes serve it), or on a signal, or when a
        # serving node dies: a recorder that cannot write must not leave the run going on unrecorded
        died = None
        while stopping["sig"] is None and procs[-1].poll() is None and died is None:
            died = next((n for n, p in zip(names[:-1], procs[:-1]) if p.poll() is not None), None)
            time.sleep(0.05)
        if stopping["sig"] is not None:
            print(f"stopping on {signal.Signals(stopping['sig']).name}", file=out, flush=True)
        if died is not None:
            code = procs[names.index(died)].returncode
            print(f"{died} exited with code {code}: stopping the run", file=out, flush=True)
        stop(procs)
        codes = [p.wait() for p in procs]
        print(f"stopped: exit codes {codes}", file=out, flush=True)
        if died is not None:
            return 1
        if stopping["sig"] is not None:
            return 0 if all(c in (0, -signal.SIGINT, 130) for c in codes) else 1
        return max(codes) if codes else 0
    finally:
        stop(procs)
        for s, h in old.items():
            signal.signal(s, h)
