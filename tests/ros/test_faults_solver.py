"""The solver node under misuse, over real DDS (issue "Hold up under faults"): step services with
Gazebo's semantics, parameters validated live, hostile inputs that cannot end a run.

One node process serves several checks; every fault the tests inject is counted in FAULTS, and a
traceback in the node's output fails the test that drove it.  Each node runs in a namespace and under a
name of its own (a domain can be shared by a concurrent test process: /diagnostics is absolute, so the
probe keeps only its node's statuses)."""
import itertools
import math
import os
import subprocess
import sys
import time

import pytest

from graph_helpers import domain as graph_domain, env as graph_env, spawn
from ros_required import require_ros

rclpy = require_ros()
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseArray, Vector3  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from strainbeam_msgs.msg import BeamState, ExternalLoad, ExternalLoadArray  # noqa: E402
from strainbeam_msgs.srv import StepN  # noqa: E402

from strainbeam_ros.ros import solver_node  # noqa: E402

QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
_runs = itertools.count()
FAULTS = {"injected": 0}  # fault inputs sent to a node (the report's count)


class Probe:
    """A node of the test's own: subscriptions, clients, and waits on events (never on sleeps)."""

    def __init__(self, domain, proc, ns, name):
        self.proc = proc
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("probe", namespace=ns, context=self.ctx)
        self.ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.states, self.diags = [], []
        self.node.create_subscription(BeamState, "beam/state", self.states.append, QOS)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: m.status[0].name == name
                                      and self.diags.append(m), QOS)
        self.node.create_subscription(PoseArray, "beam/poses", lambda m: None, QOS)  # wait_for_subscribers
        # every client made at once, before the node is up: a request sent right after a client first sees
        # its service can be lost while the reply path is still being matched
        self.clients = {srv_name: self.node.create_client(srv, f"{ns}/{name}/{srv_name}") for srv, srv_name in (
            (StepN, "step_n"), (Trigger, "step"), (Trigger, "pause"), (Trigger, "resume"), (Trigger, "reset"),
            (GetParameters, "get_parameters"), (SetParameters, "set_parameters"))}
        for srv_name, c in self.clients.items():
            assert c.wait_for_service(timeout_sec=60), srv_name

    def client(self, srv, name):
        return self.clients[name]

    def call_async(self, srv, name, request):
        return self.client(srv, name).call_async(request)

    def wait(self, done, timeout=60.0, what="condition"):
        t_end = time.monotonic() + timeout
        while not done():
            assert time.monotonic() < t_end, f"timed out waiting for {what}"
            assert self.proc.poll() is None, f"node exited while waiting for {what}: {self.proc.stdout.read()}"
            self.ex.spin_once(timeout_sec=0.02)

    def result(self, future, what):
        self.wait(future.done, what=what)
        return future.result()

    def call(self, srv, name, request):
        return self.result(self.call_async(srv, name, request), name)

    def set_param(self, name, value):
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return self.call(SetParameters, "set_parameters", req).results[0]

    def get_params(self, names):
        values = self.call(GetParameters, "get_parameters", GetParameters.Request(names=list(names))).values
        return {n: Parameter.from_parameter_msg(
            Parameter(n).to_parameter_msg().__class__(name=n, value=v)).value for n, v in zip(names, values)}

    def close(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(timeout=30)
        rclpy.shutdown(context=self.ctx)


def start(*params):
    """A solver node in a namespace and under a name of this run's own; (process, probe)."""
    domain, k = graph_domain(), next(_runs)
    ns, name = f"/faults_{os.getpid()}_{k}", f"solver_{os.getpid()}_{k}"
    args = [sys.executable, "-m", "strainbeam_ros.ros.solver_node", "--ros-args", "-r", f"__ns:={ns}",
            "-r", f"__node:={name}"]
    for prm in params:
        args += ["-p", prm]
    proc = subprocess.Popen(args, env=graph_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    return proc, Probe(domain, proc, ns, name)


def p_kv(diag):
    return {kv.key: kv.value for kv in diag.status[0].values}


def _no_traceback(log):
    assert "Traceback" not in log, log


@pytest.fixture
def lockstep_node():
    # 10^5 steps of the 1 m cantilever: a step_n of 2^32 - 1 cannot reach the end before it is paused
    proc, probe = start("case:=cantilever_1m", "pace:=lockstep", "duration:=100.0", "wait_for_subscribers:=1")
    try:
        yield probe
    finally:
        probe.close()
        _no_traceback(proc.stdout.read())


def test_step_services_parameters_and_reset_while_stepping(lockstep_node):
    p = lockstep_node
    steps = lambda: [m.step for m in p.states]  # noqa: E731
    p.wait(lambda: p.states, what="the initial state")

    # -- step_n N in lock-step: exactly N steps, and the answer only once they are done
    r = p.call(StepN, "step_n", StepN.Request(steps=5))
    assert r.success and r.step == 5 and (r.sim_time.sec, r.sim_time.nanosec) == (0, 5_000_000), r
    p.wait(lambda: steps()[-1] == 5, what="step 5")
    assert steps() == [0, 1, 2, 3, 4, 5]
    r = p.call(StepN, "step_n", StepN.Request(steps=0))  # nothing in between: still at step 5
    assert r.success and r.step == 5
    r = p.call(Trigger, "step", Trigger.Request())
    assert r.success and r.message.startswith("step 6,"), r.message

    # -- parameters: every bad value refused with its reason, get_parameters unchanged
    names = ["rate", "pace", "publish_every", "aero_timeout", "command_timeout", "max_load_force", "case",
             "modes", "aero_mode", "duration"]
    before = p.get_params(names)
    bad = [("rate", -5.0, "rate: must be a number > 0"), ("rate", math.nan, "rate: must be a number > 0"),
           ("rate", "garbage", "rate: must be a number"), ("pace", "garbage", "pace: must be one of"),
           ("publish_every", 0, "publish_every: must be an integer >= 1"),
           ("aero_timeout", 0.0, "aero_timeout: must be a number > 0"),
           ("command_timeout", -1.0, "command_timeout: must be a number > 0"),
           ("max_load_force", math.nan, "max_load_force: must be a number"),
           ("case", "/etc/shadow", "case is read-only while running"),
           ("modes", 3, "modes is read-only while running"),
           ("aero_mode", "embedded", "aero_mode is read-only while running"),
           ("duration", 5.0, "duration is read-only while running")]
    for name, value, reason in bad:
        FAULTS["injected"] += 1
        res = p.set_param(name, value)
        assert not res.successful and reason in res.reason, (name, value, res.reason)
    after = p.get_params(names)
    assert after.keys() == before.keys()
    assert all(after[n] == before[n] for n in names), (before, after)
    assert p.get_params(["rate"])["rate"] == 1.0

    # -- valid changes apply at once: publish_every 3 decimates the very next steps
    assert p.set_param("publish_every", 3).successful
    assert p.set_param("rate", 0.5).successful and p.get_params(["rate"])["rate"] == 0.5
    n0 = len(p.states)
    r = p.call(StepN, "step_n", StepN.Request(steps=6))  # steps 7..12: published 9 and 12
    assert r.success and r.step == 12
    p.wait(lambda: steps()[-1] == 12, what="step 12")
    assert steps()[n0:] == [9, 12]
    assert p.set_param("publish_every", 1).successful
    r = p.call(StepN, "step_n", StepN.Request(steps=1))
    p.wait(lambda: steps()[-1] == 13, what="step 13")

    # -- a huge step_n, then pause: the node answers meanwhile, the pause stops it
    FAULTS["injected"] += 1
    big = p.call_async(StepN, "step_n", StepN.Request(steps=2**32 - 1))
    p.wait(lambda: steps()[-1] >= 40, what="the long step_n under way")
    assert not big.done()
    # the rate in effect (diagnostics every 10 steps) is the one set above
    p.wait(lambda: any(d.status[0].values and int(p_kv(d)["step"]) >= 20 for d in p.diags), what="diagnostics")
    assert [p_kv(d)["rate"] for d in p.diags if int(p_kv(d)["step"]) >= 20][0] == "0.5"
    assert p.get_params(["pace"])["pace"] == "lockstep"  # responsive while it steps
    paused = p.call(Trigger, "pause", Trigger.Request())
    assert paused.success
    at_pause = int(paused.message.split("(step ")[1].split(",")[0])
    r = p.result(big, "the interrupted step_n")
    assert not r.success and f"paused after {r.step - 13} of {2**32 - 1} steps" in r.message, r.message
    assert r.step == at_pause  # not one step after the pause was served
    r2 = p.call(StepN, "step_n", StepN.Request(steps=0))
    assert r2.step == at_pause

    # -- while paused, step and step_n still advance exactly
    r = p.call(StepN, "step_n", StepN.Request(steps=3))
    assert r.success and r.step == at_pause + 3

    # -- while running freely: refused with the reason
    assert p.call(Trigger, "resume", Trigger.Request()).success
    assert p.set_param("pace", "fast").successful
    for srv, name, req in ((Trigger, "step", Trigger.Request()), (StepN, "step_n", StepN.Request(steps=5))):
        FAULTS["injected"] += 1
        r = p.call(srv, name, req)
        assert not r.success and "running freely (pace fast)" in r.message, r.message
    assert p.call(Trigger, "pause", Trigger.Request()).success

    # -- reset while a step_n is in flight: the request ends, the run restarts from step 0
    FAULTS["injected"] += 1
    big = p.call_async(StepN, "step_n", StepN.Request(steps=2**32 - 1))
    mark = steps()[-1]
    p.wait(lambda: steps()[-1] >= mark + 20, what="the second long step_n")
    reset = p.call(Trigger, "reset", Trigger.Request())
    assert reset.success and "(step 0," in reset.message
    r = p.result(big, "the step_n cut by the reset")
    assert not r.success and "reset after" in r.message and r.step == 0, r
    r = p.call(StepN, "step_n", StepN.Request(steps=2))
    assert r.success and r.step == 2 and (r.sim_time.sec, r.sim_time.nanosec) == (0, 2_000_000)
    p.wait(lambda: steps()[-1] == 2, what="step 2 after the reset")
    assert steps()[-3:] == [0, 1, 2]
    print(f"fault inputs so far: {FAULTS['injected']}")


def _load(frame="world", fz=1.0, sec=0, station="tip"):
    m = ExternalLoadArray(loads=[ExternalLoad(station=station, force=Vector3(z=fz))])
    m.header.frame_id = frame
    m.header.stamp.sec = sec
    return m


def test_hostile_inputs_are_rejected_counted_and_the_run_completes():
    steps = 30
    proc, p = start("case:=hale_wing_flap", "aero_mode:=embedded", "pace:=lockstep", f"duration:={steps * 0.01}",
                    "wait_for_subscribers:=1")
    try:
        loads = p.node.create_publisher(ExternalLoadArray, "loads/external", QoSProfile(
            depth=5000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST))
        flap = p.node.create_publisher(JointState, "control_surfaces/command", QOS)
        p.wait(lambda: p.states and loads.get_subscription_count() and flap.get_subscription_count(),
               what="the solver and its command subscriptions")

        def rejected(key):
            return max([int(p_kv(d).get(f"{key}_rejected", 0)) for d in p.diags] or [0])

        # one of each, every one waited for on /diagnostics: its reason, its count
        singles = [
            (loads, _load(frame="garbage"), "loads", "unknown frame 'garbage' (known: world, body, wing"),
            (loads, _load(frame="body"), "loads", "frame 'body' is not accepted here"),
            (loads, _load(fz=1e30), "loads", "|force| = 1e+30 N exceeds max_load_force = 1e+06 N"),
            (loads, _load(sec=2**31 - 1), "loads", "stamped t = 2147483647 s, after the run's end at t = 0.3 s"),
            (flap, JointState(name=["flap"], position=[0.1], velocity=[1e300]), "control",
             "deflection rate 1e+300 rad/s of 'flap' exceeds max_deflection_rate = 100 rad/s"),
        ]
        stamped = JointState(name=["flap"], position=[0.1])
        stamped.header.stamp.sec = 2**31 - 1
        singles.append((flap, stamped, "control", "after the run's end"))
        for k, (pub, msg, key, reason) in enumerate(singles):
            FAULTS["injected"] += 1
            n = rejected(key)
            pub.publish(msg)
            p.wait(lambda: rejected(key) == n + 1, what=f"the rejection of {reason!r}")
            assert reason in p.diags[-1].status[0].message, p.diags[-1].status[0].message
            assert p.diags[-1].status[0].level == b"\x01"

        # a burst of 5000 loads at (at most) the documented 1 kHz, two thirds of them bad, the last one bad
        sent, bad = 5000, 0
        t0 = time.monotonic()
        for i in range(sent):
            if i % 3 == 0 and i != sent - 1:
                msg = _load(fz=1.0 + i * 1e-4)
            else:
                msg = _load(frame="garbage") if i % 3 == 1 else _load(fz=1e30)
                bad += 1
            loads.publish(msg)
            if i % 10 == 9:  # 10 per 10 ms
                time.sleep(max(0.0, t0 + (i + 1) * 1e-3 - time.monotonic()))
        FAULTS["injected"] += bad
        total = len([s for s in singles if s[2] == "loads"]) + sent

        def loads_seen():
            kv = p_kv(p.diags[-1]) if p.diags else {}
            return int(kv.get("loads_received", 0)) + int(kv.get("loads_dropped", 0))

        p.wait(lambda: loads_seen() == total, what="every load of the burst taken or counted as dropped")
        r = p.call(StepN, "step_n", StepN.Request(steps=steps))
        assert r.success and r.step == steps, r  # none of them ended the run
        t_end = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < t_end:
            p.ex.spin_once(timeout_sec=0.05)
        for _ in range(40):
            p.ex.spin_once(timeout_sec=0.02)
        assert proc.wait(timeout=30) == 0
    finally:
        p.close()
    log = proc.stdout.read()
    _no_traceback(log)
    final = p_kv(p.diags[-1])
    assert p.diags[-1].status[0].message == "finished" and final["step"] == str(steps)
    received, rej, dropped = (int(final[f"loads_{k}"]) for k in ("received", "rejected", "dropped"))
    # what a single publisher sent is accounted for: taken by the callback, or missing from its sequence
    assert received + dropped == total
    # every bad load taken was rejected; a bad one dropped before the callback is among the dropped
    assert 4 + bad - dropped <= rej <= 4 + bad
    if dropped == 0:
        assert rej == 4 + bad
    assert int(final["control_rejected"]) == 2
    assert int(final["rejected_commands"]) == rej + 2
    print(f"burst: sent {sent} ({bad} bad), received {received - 4}, rejected {rej - 4}, dropped {dropped}; "
          f"fault inputs so far: {FAULTS['injected']}")


@pytest.mark.parametrize("param, line", [
    ("rate:=-5", "parameter rate: must be a number > 0 (finite), got -5"),
    ("publish_every:=0", "parameter publish_every: must be an integer >= 1, got 0"),
])
def test_a_bad_start_up_value_is_one_line_and_exit_2(param, line):
    FAULTS["injected"] += 1
    proc = spawn(graph_domain(), "solver_node", param)
    out, _ = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert out.strip().splitlines() == [f"strainbeam solver_node: error: {line}"]
