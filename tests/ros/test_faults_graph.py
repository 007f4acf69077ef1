"""Faults around a running graph (issue "hold up under faults"): signals to the launcher and to every
node, dying peers, two runs on one domain, a far stamp, a reset during a recording, absurd bags at
replay, and the listening sockets.  Each test injects one fault and asserts the behaviour; no output
of any process may hold a Python traceback (FAULTS counts the inputs tried and the tracebacks seen)."""
import os
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from graph_helpers import domain as graph_domain, env as graph_env, spawn
from ros_required import require_ros

rclpy = require_ros()
import rclpy.executors  # noqa: E402

from strainbeam_ros.io import bag  # noqa: E402

FAULTS = {"inputs": 0, "tracebacks": 0}
LOOPBACK = {"127.0.0.1", "::1"}


def _clean(text: str) -> bool:
    """No Python traceback in a process's output; counted."""
    FAULTS["inputs"] += 1
    bad = "Traceback (most recent call last)" in text or "RCLError" in text or "ExternalShutdownException" in text
    FAULTS["tracebacks"] += bad
    return not bad


class Proc:
    """A process with its output read by a thread, so a test can wait for a line without blocking."""

    def __init__(self, args, env):
        self.p = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self.cond = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.p.stdout:
            with self.cond:
                self.lines.append(line)
                self.cond.notify_all()
        with self.cond:
            self.lines.append(None)  # end of output
            self.cond.notify_all()

    def wait_line(self, pattern, timeout=600.0) -> str:
        rx = re.compile(pattern)
        with self.cond:
            assert self.cond.wait_for(lambda: any(l is not None and rx.search(l) for l in self.lines) or
                                      None in self.lines, timeout), f"no line {pattern!r}:\n{self.text}"
            hit = [l for l in self.lines if l is not None and rx.search(l)]
            assert hit, f"ended without a line {pattern!r}:\n{self.text}"
            return hit[0]

    @property
    def text(self) -> str:
        return "".join(l for l in self.lines if l is not None)

    def finish(self, timeout=120.0) -> int:
        try:
            code = self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            # a hung launcher: SIGABRT makes its faulthandler (-X faulthandler, _launch) print every thread's
            # stack into the output, which the failure then shows
            self.p.send_signal(signal.SIGABRT)
            with self.cond:
                self.cond.wait_for(lambda: None in self.lines, 30.0)
            raise AssertionError(f"{' '.join(map(str, self.p.args[1:]))} still running after {timeout:g} s:\n{self.text}") from None
        with self.cond:
            self.cond.wait_for(lambda: None in self.lines, 10.0)
        return code

    def kill(self):
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGTERM)
            try:
                self.p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.p.kill()


def _launch(dom, *args):
    return Proc([sys.executable, "-X", "faulthandler", "-m", "strainbeam_ros.cli", "launch", *args], graph_env(dom))


def _pids(text):
    return {name: int(pid) for name, pid in re.findall(r"(\w+) \(pid (\d+)\)", text)}


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _wait_stepping(dom, launched=None, timeout=600.0):  # a fresh checkout compiles the step kernels first
    """Until the run's /clock has passed its initial time: the solver is stepping and recorded."""
    from rosgraph_msgs.msg import Clock

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom)
    try:
        node = rclpy.create_node("stepping_probe", context=ctx)
        seen = []
        node.create_subscription(Clock, "/clock", lambda m: seen.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        t_end = time.monotonic() + timeout
        while not (seen and max(seen) > 0):
            assert time.monotonic() < t_end, "the run never stepped:\n" + (launched.text if launched else "")
            ex.spin_once(timeout_sec=0.05)
    finally:
        rclpy.shutdown(context=ctx)


def _topics_of(folder):
    return {m.topic for m in bag.read_messages(folder)}


# ---- clean stops ------------------------------------------------------------------------------

@pytest.mark.parametrize("sig, when, pace", [
    (signal.SIGINT, "running", "fast"),
    (signal.SIGTERM, "running", "realtime"),
    (signal.SIGINT, "start-up", "fast"),
])
def test_a_signal_to_launch_stops_every_node_without_a_traceback(tmp_path, sig, when, pace):
    out = tmp_path / "bag"
    dom = graph_domain()
    p = _launch(dom, "hale_wing_aero", "--pace", pace, "--duration", "60", "--record", str(out))
    try:
        pids = _pids(p.wait_line(r"^launched: "))
        assert set(pids) == {"recorder", "aero_node", "solver_node"}
        if when == "running":
            _wait_stepping(dom, p)
        p.p.send_signal(sig)
        code = p.finish()
    finally:
        p.kill()
    text = p.text
    assert _clean(text), text
    # README: 130 when interrupted; SIGTERM (a service manager's stop) is an ordinary end
    assert code == (130 if sig == signal.SIGINT else 0), text
    assert not any(_alive(pid) for pid in pids.values())
    codes = [int(c) for c in re.search(r"stopped: exit codes \[([^\]]*)\]", text).group(1).split(",")]
    # every node stopped on its own, none was killed (one still starting its interpreter ends on SIGTERM)
    assert all(c in ((0, 130) if when == "running" else (0, 130, -signal.SIGTERM)) for c in codes), text
    recorder = codes[list(pids).index("recorder")]
    # the bag finalized (a recorder stopped while its interpreter started had no bag yet)
    assert (out / "metadata.yaml").is_file() or (recorder == -signal.SIGTERM and not out.exists()), text
    if when == "running":
        assert "/beam/poses" in _topics_of(out)


@pytest.mark.parametrize("module, params, sig", [
    ("solver_node", ["case:=cantilever_1m", "pace:=lockstep"], signal.SIGINT),
    ("solver_node", ["case:=cantilever_1m", "pace:=realtime", "duration:=100.0"], signal.SIGTERM),
    ("aero_node", ["case:=hale_wing_aero"], signal.SIGINT),
    ("aero_node", ["case:=hale_wing_aero"], signal.SIGTERM),
    ("controller_node", [], signal.SIGINT),
    ("controller_node", [], signal.SIGTERM),
    ("recorder_node", ["output:={tmp}/bag"], signal.SIGINT),
])
def test_a_signal_to_a_node_alone_stops_it_without_a_traceback(tmp_path, module, params, sig):
    dom = graph_domain()
    node = {"solver_node": "strainbeam_solver", "aero_node": "strainbeam_aero",
            "controller_node": "strainbeam_controller", "recorder_node": "strainbeam_recorder"}[module]
    # the environment of a user's shell: no profile named; the node applies the loopback profile itself
    env = {k: v for k, v in graph_env(dom).items() if not k.startswith(("FASTRTPS_", "STRAINBEAM_DDS"))}
    args = [sys.executable, "-m", f"strainbeam_ros.ros.{module}", "--ros-args"]
    for q in params:
        args += ["-p", q.format(tmp=tmp_path)]
    p = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom)
    try:
        probe = rclpy.create_node("probe", context=ctx)
        t_end = time.monotonic() + 120
        while time.monotonic() < t_end and p.poll() is None and \
                node not in [n for n, _ in probe.get_node_names_and_namespaces()]:
            time.sleep(0.05)
        assert p.poll() is None, p.stdout.read()
        socks = _inet_sockets(p.pid)
        assert socks and all(a in LOOPBACK for _, a in socks), socks  # loopback only, started alone
        p.send_signal(sig)
        code = p.wait(timeout=60)
    finally:
        rclpy.shutdown(context=ctx)
        if p.poll() is None:
            p.kill()
    text = p.stdout.read()
    assert _clean(text), text
    expected = 0 if module == "recorder_node" else (130 if sig == signal.SIGINT else 0)  # docs/ros_service.md
    assert code == expected, text


@pytest.mark.parametrize("victim", ["recorder", "aero_node"])
def test_a_peer_killed_mid_run_is_one_line_and_the_rest_stops_cleanly(tmp_path, victim):
    out = tmp_path / "bag"
    dom = graph_domain()
    p = _launch(dom, "hale_wing_aero", "--pace", "realtime", "--duration", "60", "--record", str(out))
    try:
        pids = _pids(p.wait_line(r"^launched: "))
        _wait_stepping(dom, p)
        mcap = out / "bag_0.mcap"
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and not (mcap.is_file() and mcap.stat().st_size > 0):
            time.sleep(0.05)  # mid-run: the recorder has written its first chunk
        os.kill(pids[victim], signal.SIGKILL)
        code = p.finish()
    finally:
        p.kill()
    text = p.text
    assert _clean(text), text
    assert re.search(rf"^{victim} exited with code -9: stopping the run$", text, re.M), text
    assert code == 1, text
    codes = [int(c) for c in re.search(r"stopped: exit codes \[([^\]]*)\]", text).group(1).split(",")]
    names = list(pids)
    assert all(c in (0, 130) for n, c in zip(names, codes) if n != victim), text
    if victim == "aero_node":  # the recorder finalized its bag
        assert (out / "metadata.yaml").is_file()
    else:  # killed: the bag is repairable up to its last chunk
        assert not (out / "metadata.yaml").exists()


# ---- isolation ----------------------------------------------------------------------------------

def test_two_namespaced_launches_on_one_domain_complete_and_record_only_themselves(tmp_path):
    dom = graph_domain()
    runs = {ns: _launch(dom, "cantilever_1m", "--duration", "0.3", "--set", "structure.elements=5", "--namespace", ns,
                        "--record", str(tmp_path / ns)) for ns in ("run_a", "run_b")}
    try:
        codes = {ns: p.finish(timeout=300) for ns, p in runs.items()}
    finally:
        for p in runs.values():
            p.kill()
    for ns, p in runs.items():
        assert _clean(p.text), p.text
        assert codes[ns] == 0, p.text
        assert f"namespace /{ns}" in p.text
        # the graph it listed (a 0.3 s run may be over before the listing sees its nodes): only its own
        nodes = re.findall(r"^  (/\S+)$", p.text, re.M)
        assert all(n.startswith(f"/{ns}/") for n in nodes), p.text
        topics = _topics_of(tmp_path / ns)
        # every topic of the run, /clock and /diagnostics included, under its namespace; nothing else
        assert {f"/{ns}/beam/poses", f"/{ns}/clock", f"/{ns}/diagnostics"} <= topics, topics
        assert all(t.startswith(f"/{ns}/") for t in topics), topics
        steps = [m for m in bag.read_messages(tmp_path / ns, topics=[f"/{ns}/beam/poses"])]
        assert len(steps) == 301  # 0.3 s at 1 ms: this run's steps only, once each
        assert len({m.log_time_ns for m in steps}) == 301


def test_a_second_launch_in_a_namespace_taken_refuses_in_one_line():
    dom = graph_domain()
    first = _launch(dom, "cantilever_1m", "--pace", "lockstep", "--set", "structure.elements=5")
    others = []
    try:
        first.wait_line(r"/beam/poses  \[")
        second = _launch(dom, "cantilever_1m", "--pace", "lockstep", "--set", "structure.elements=5")
        others.append(second)
        code = second.finish(timeout=120)
        text = second.text
        assert _clean(text), text
        assert code == 2, text
        lines = [l for l in text.splitlines() if l.strip()]
        # it names the run holding the namespace: its solver, or (when discovery on a loaded machine has not
        # shown the solver within the claim window) that run's launcher
        assert len(lines) == 1 and "--namespace" in lines[0], text
        assert "/strainbeam_solver " in lines[0] or "/strainbeam_launch " in lines[0], text
        assert "launched" not in text
        # in its own namespace the same case runs beside the first
        third = _launch(dom, "cantilever_1m", "--duration", "0.05", "--set", "structure.elements=5",
                        "--namespace", "other")
        others.append(third)
        assert third.finish(timeout=300) == 0, third.text
        assert _clean(third.text)
        assert first.p.poll() is None  # the first run was not disturbed
    finally:
        for p in [first, *others]:  # a failed check must not leave a launch (and its nodes) running
            p.kill()


# ---- bags that cannot be poisoned ---------------------------------------------------------------

def _probe(dom):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom)
    node = rclpy.create_node("fault_probe", context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return ctx, node, ex


def _spin_until(ex, cond, timeout, what):
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, what
        ex.spin_once(timeout_sec=0.05)


def test_a_far_stamp_is_recorded_at_the_sim_time_and_replay_ends(tmp_path):
    from geometry_msgs.msg import PoseArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from strainbeam_msgs.msg import ExternalLoad, ExternalLoadArray
    from strainbeam_msgs.srv import StepN

    dom = graph_domain()
    out = tmp_path / "bag"
    rec = spawn(dom, "recorder_node", f"output:={out}")
    solver = spawn(dom, "solver_node", "case:=cantilever_1m", "pace:=lockstep", "overrides:=['structure.elements=5']",
                   "wait_for_subscribers:=2")  # the recorder and this probe get the initial state
    ctx, node, ex = _probe(dom)
    poses = []
    try:
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(ExternalLoadArray, "loads/external", qos)
        node.create_subscription(PoseArray, "beam/poses", poses.append, qos)
        step_n = node.create_client(StepN, "/strainbeam_solver/step_n")
        _spin_until(ex, lambda: pub.get_subscription_count() >= 2 and step_n.service_is_ready() and poses, 120,
                    "solver and recorder subscribed to loads/external")
        fut = step_n.call_async(StepN.Request(steps=50))
        _spin_until(ex, lambda: fut.done() and len(poses) >= 51, 60, "50 steps")
        msg = ExternalLoadArray()
        msg.header.stamp.sec, msg.header.stamp.nanosec = 2**31 - 1, 0
        msg.header.frame_id = "world"
        msg.loads = [ExternalLoad(station="tip")]
        pub.publish(msg)
        fut = step_n.call_async(StepN.Request(steps=50))
        _spin_until(ex, lambda: fut.done() and len(poses) >= 101, 60, "100 steps")
    finally:
        rclpy.shutdown(context=ctx)
        rec.send_signal(signal.SIGINT)
        solver.send_signal(signal.SIGINT)
        rec_code, solver_code = rec.wait(timeout=60), solver.wait(timeout=60)
    rec_out, solver_out = rec.stdout.read(), solver.stdout.read()
    assert _clean(rec_out) and _clean(solver_out), rec_out + solver_out
    assert rec_code == 0 and solver_code == 130, rec_out + solver_out
    info = bag.bag_info(out)
    assert info.end_ns <= 100 * 10**6, info.end_ns  # the bag ends at the run's last sim time, not in 2038
    far = [m for m in bag.read_messages(out, topics=["/loads/external"])]
    assert len(far) == 1
    # recorded at the sim time the recorder had when it arrived: a step's time (dt = 1 ms) of the run; it
    # may be a few steps before the solver's 50 ms, as the recorder's /clock can lag on a loaded machine
    # (seen: 46 ms with the suite's two workers)
    assert 0 < far[0].log_time_ns <= 100 * 10**6 and far[0].log_time_ns % 10**6 == 0, far[0].log_time_ns
    payload = deserialize_message(bytes(far[0].data), ExternalLoadArray)
    assert payload.header.stamp.sec == 2**31 - 1  # its own stamp stays in the payload
    # replay of that bag terminates
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "replay", str(out), "--rate", "100"],
                       env=graph_env(graph_domain()), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and _clean(r.stdout + r.stderr), r.stdout + r.stderr


def test_replay_of_a_bag_with_an_absurd_span_says_so_and_ends(tmp_path):
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    path = tmp_path / "absurd"
    with bag.BagWriter(path) as w:
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(5):
            c = Clock()
            c.clock.nanosec = k * 10**6
            w.write("/clock", k * 10**6, serialize_message(c))
        c = Clock()
        c.clock.sec = 2**31 - 1
        w.write("/clock", (2**31 - 1) * 10**9, serialize_message(c))  # as an older recorder logged it
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "replay", str(path)],
                       env=graph_env(graph_domain()), capture_output=True, text=True, timeout=120)
    text = r.stdout + r.stderr
    assert r.returncode == 0 and _clean(text), text
    assert len(re.findall(r"looks absurd", text)) == 1, text
    assert len(re.findall(r"skipping 2\.14748e\+09 s of bag time", text)) == 1, text


def test_a_reset_during_a_recording_keeps_log_times_increasing_with_a_marker(tmp_path):
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message
    from std_srvs.srv import Trigger
    from strainbeam_msgs.srv import StepN

    dom = graph_domain()
    out = tmp_path / "bag"
    rec = spawn(dom, "recorder_node", f"output:={out}")
    solver = spawn(dom, "solver_node", "case:=cantilever_1m", "pace:=lockstep", "overrides:=['structure.elements=5']",
                   "wait_for_all_topics:=true", "wait_for_subscribers:=2")
    ctx, node, ex = _probe(dom)
    poses = []
    try:
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        node.create_subscription(PoseArray, "beam/poses", poses.append,
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        step_n = node.create_client(StepN, "/strainbeam_solver/step_n")
        reset = node.create_client(Trigger, "/strainbeam_solver/reset")
        _spin_until(ex, lambda: step_n.service_is_ready() and reset.service_is_ready() and poses, 120, "solver up")
        for call, n_after in ((lambda: step_n.call_async(StepN.Request(steps=30)), 31),
                              (lambda: reset.call_async(Trigger.Request()), 32),
                              (lambda: step_n.call_async(StepN.Request(steps=10)), 42)):
            fut = call()
            _spin_until(ex, lambda: fut.done() and len(poses) >= n_after, 60, f"{n_after} poses")
    finally:
        rclpy.shutdown(context=ctx)
        rec.send_signal(signal.SIGINT)
        solver.send_signal(signal.SIGINT)
        rec_code, solver_code = rec.wait(timeout=60), solver.wait(timeout=60)
    text = rec.stdout.read() + solver.stdout.read()
    assert _clean(text), text
    assert rec_code == 0 and solver_code == 130, text
    msgs = list(bag.read_messages(out, topics=["/beam/poses", "/clock"]))
    for topic in ("/beam/poses", "/clock"):
        times = [m.log_time_ns for m in msgs if m.topic == topic]
        assert len(times) == 42, (topic, len(times))  # 31 before the reset, 11 after (its initial state)
        assert all(b > a for a, b in zip(times, times[1:])), topic  # never back, never twice
    stamps = [deserialize_message(bytes(m.data), PoseArray).header.stamp for m in msgs if m.topic == "/beam/poses"]
    assert [s.nanosec // 10**6 for s in stamps] == list(range(31)) + list(range(11))  # payloads: the sim time
    marks = [m for m in bag.read_messages(out, topics=["/diagnostics"])
             if b"reset: sim time went back" in bytes(m.data)]
    assert len(marks) == 1
    # the marker sits between the two segments
    before = [m.log_time_ns for m in msgs if m.topic == "/clock"][30]
    assert before < marks[0].log_time_ns


# ---- loopback by default -------------------------------------------------------------------------

def _inet_sockets(pid):
    """(proto, local address) of every inet socket the process holds, from /proc/<pid>/fd and /proc/net."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        m = re.fullmatch(r"socket:\[(\d+)\]", link)
        if m:
            inodes.add(m.group(1))
    out = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{proto}") as f:
            next(f)
            for row in f:
                cols = row.split()
                if cols[9] in inodes:
                    out.append((proto, _address(cols[1].split(":")[0])))
    return out


def _address(hexaddr: str) -> str:
    import ipaddress

    raw = bytes.fromhex(hexaddr)
    if len(raw) == 4:
        return str(ipaddress.IPv4Address(raw[::-1]))
    words = [raw[i:i + 4][::-1] for i in range(0, 16, 4)]
    a = ipaddress.IPv6Address(b"".join(words))
    return str(a.ipv4_mapped) if a.ipv4_mapped else str(a)


@pytest.mark.parametrize("network", [False, True])
def test_the_nodes_listen_on_loopback_only_unless_network(network):
    dom = graph_domain()
    p = _launch(dom, "hale_wing_aero", "--pace", "lockstep", *(["--network"] if network else []))
    try:
        pids = _pids(p.wait_line(r"^launched: "))
        p.wait_line(r"/beam/poses  \[")
        socks = {name: _inet_sockets(pid) for name, pid in [*pids.items(), ("launch", p.p.pid)]}
    finally:
        p.p.send_signal(signal.SIGINT)
        code = p.finish()
    assert _clean(p.text) and code == 130, p.text
    assert all(socks.values()), socks  # every process has its DDS sockets
    outside = {name: [s for s in ss if s[1] not in LOOPBACK] for name, ss in socks.items()}
    if network:  # the normal interfaces: the test can tell
        assert all(outside.values()), socks
    else:
        assert not any(outside.values()), outside


def test_zz_fault_inputs_ended_without_a_traceback():
    print(f"fault inputs tried: {FAULTS['inputs']}, ending in a traceback: {FAULTS['tracebacks']}")
    assert FAULTS["tracebacks"] == 0
