"""The bag player (`strainbeam replay`, ros/replay_node.py) in its own process over real DDS.

A probe in this process subscribes raw (the bytes as they travel) with message info, so the
publisher's send time (`source_timestamp`) gives the player's order and timing, and the
arrival time gives what a subscriber sees.
"""
import os
import signal
import statistics
import subprocess
import sys
import time

import pytest

from graph_helpers import domain as _domain
from ros_required import require_ros

rclpy = require_ros()
from geometry_msgs.msg import Pose, PoseArray  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from strainbeam_msgs.msg import StrainGauge, StrainGaugeArray  # noqa: E402
from strainbeam_msgs.srv import Seek, SetRate  # noqa: E402

from strainbeam_ros import cli  # noqa: E402
from strainbeam_ros.io.bag import BagWriter  # noqa: E402
from strainbeam_ros.io.bag.writer import qos_profile, qos_yaml  # noqa: E402
from strainbeam_ros.ros import replay_node as rn  # noqa: E402

T0 = 5_000_000_000  # bag times start at 5 s of sim time, so bag time is not confused with offsets
MS = 1_000_000
TYPES = {"/strain_gauges": StrainGaugeArray, "/beam/poses": PoseArray, "/clock": Clock, "/status": String}
PLAYER = "/strainbeam_player"


_PROCS = []  # every process a test started, ended at its teardown


@pytest.fixture(autouse=True)
def _end_processes():
    """A failed assertion must not leave a player (a looping one never ends) or a controller behind."""
    yield
    while _PROCS:
        p = _PROCS.pop()
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _stamp(msg, t):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
    return msg


def make_bag(path, seconds=2.0):
    """~`seconds` of 100 Hz gauges, poses and /clock (2 ms apart) plus a 10 Hz latched status.

    Returns the recorded (topic, log time, bytes) in log-time order."""
    recorded = []
    status_qos = qos_yaml([qos_profile(history="keep_last", depth=5, durability="transient_local")])
    with BagWriter(path) as bag:
        bag.add_topic("/strain_gauges", "strainbeam_msgs/msg/StrainGaugeArray")
        bag.add_topic("/beam/poses", "geometry_msgs/msg/PoseArray")
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.add_topic("/status", "std_msgs/msg/String", status_qos)
        for k in range(int(round(seconds * 100)) + 1):
            t = T0 + k * 10 * MS
            g = _stamp(StrainGaugeArray(), t)
            g.gauges = [StrainGauge(name=f"g{i}", strain=1e-4 * k + i, true_strain=1e-4 * k, valid=True)
                        for i in range(3)]
            p = _stamp(PoseArray(), t + 2 * MS)
            p.poses = [Pose() for _ in range(5)]
            p.poses[-1].position.z = 0.001 * k
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t + 4 * MS, 1_000_000_000)
            msgs = [("/strain_gauges", t, g), ("/beam/poses", t + 2 * MS, p), ("/clock", t + 4 * MS, c)]
            if k % 10 == 0:
                msgs.append(("/status", t + 6 * MS, String(data=f"status {k}")))
            for topic, tt, m in msgs:
                data = serialize_message(m)
                bag.write(topic, tt, data)
                recorded.append((topic, tt, data))
    return recorded


def wire(data):
    """The bytes a subscriber receives for `data`: Fast DDS pads a serialized payload with zeros
    to a multiple of 4 bytes (so does every bag that rosbag2 records); all else is unchanged."""
    return data + b"\0" * (-len(data) % 4)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """The bag's path and its messages (topic, log time, bytes as a subscriber receives them)."""
    path = tmp_path_factory.mktemp("replay") / "flight"
    recorded = make_bag(path)
    assert any(len(d) % 4 for _, _, d in recorded)  # so the comparison below covers the padding rule
    return str(path), [(topic, t, wire(d)) for topic, t, d in recorded]


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_PYTHON_CHECK_FIELDS="1")


def _spawn(domain, cmd):
    p = subprocess.Popen(cmd, env=_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _PROCS.append(p)
    return p


def spawn_cli(domain, *args):
    return _spawn(domain, [sys.executable, "-m", "strainbeam_ros.cli", "replay", *args])


def spawn_node(domain, *params):
    cmd = [sys.executable, "-m", "strainbeam_ros.ros.replay_node", "--ros-args"]
    for p in params:
        cmd += ["-p", p]
    return _spawn(domain, cmd)


class Probe:
    """Raw subscriptions (bytes, send time, arrival time) and clients of the player's services."""

    def __init__(self, domain, topics=tuple(TYPES), use_sim_time=False):
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("probe", context=self.ctx,
                                      parameter_overrides=[rclpy.parameter.Parameter("use_sim_time", value=True)]
                                      if use_sim_time else [])
        self.got = []  # (topic, bytes, source_timestamp ns, arrival monotonic ns)
        for topic in topics:
            self.node.create_subscription(TYPES[topic], topic, self._cb(topic), QoSProfile(depth=1000), raw=True)
        self.clients = {name: self.node.create_client(t, f"{PLAYER}/{name}")
                        for name, t in (("pause", Trigger), ("resume", Trigger), ("toggle_paused", Trigger),
                                        ("set_rate", SetRate), ("seek", Seek))}
        self.ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def _cb(self, topic):
        def cb(data, info):
            self.got.append((topic, bytes(data), info["source_timestamp"], time.monotonic_ns()))
        return cb

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)

    def spin_until(self, ready, timeout=20.0, what="condition"):
        end = time.monotonic() + timeout
        while not ready():
            assert time.monotonic() < end, f"timed out waiting for {what}"
            self.ex.spin_once(timeout_sec=0.02)

    def wait_for_player(self, proc, topics):
        def ready():
            assert proc.poll() is None, proc.stdout.read()
            return (all(self.node.count_publishers(t) >= 1 for t in topics)
                    and all(c.service_is_ready() for c in self.clients.values()))
        self.spin_until(ready, what=f"the player's publishers on {topics} and its services")
        self.spin(0.3)  # the player's side of the matching, too

    def call(self, name, **fields):
        client = self.clients[name]
        req = client.srv_type.Request()
        for k, v in fields.items():
            setattr(req, k, v)
        fut = client.call_async(req)
        self.spin_until(fut.done, timeout=10.0, what=f"{name} response")
        return fut.result()

    def wait_exit(self, proc, timeout=30.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end and proc.poll() is None:
            self.ex.spin_once(timeout_sec=0.02)
        self.spin(0.2)  # what is still in flight
        out = proc.communicate(timeout=10)[0]
        return proc.returncode, out

    def close(self):
        rclpy.shutdown(context=self.ctx)


def _by_send_time(got):
    return [(topic, data) for topic, data, _, _ in sorted(got, key=lambda g: g[2])]


def _drift(pts, rate):
    """How much longer (ns) the wall span of `pts` = [(bag time, wall time)] is than its bag span / rate.

    Robust to a stall of the noisy machine: lateness_i = wall_i - (t_i - t_0) / rate, and the
    drift is the median lateness of the last quarter minus that of the first quarter."""
    pts = sorted(pts)
    late = [w - (t - pts[0][0]) / rate for t, w in pts]
    q = max(1, len(late) // 4)
    return statistics.median(late[-q:]) - statistics.median(late[:q])


def _arrivals(got, recorded):
    """(log time, arrival time) of the delivered messages."""
    t_of = {}
    for topic, t, data in recorded:
        t_of.setdefault((topic, data), t)
    return [(t_of[(topic, data)], arrival) for topic, data, _, arrival in got]


@pytest.mark.parametrize("how, rate", [("cli", 1.0), ("node", 2.0)])
def test_replay_delivers_the_recorded_bytes_in_order_at_the_recorded_rate(bag, how, rate):
    path, recorded = bag
    domain = _domain()
    if how == "cli":
        proc = spawn_cli(domain, path, "--start-paused", "--rate", str(rate), "--wait-for-subscribers", "1")
    else:
        proc = spawn_node(domain, f"bag:={path}", "start_paused:=true", f"rate:={rate}", "wait_for_subscribers:=1")
    probe = Probe(domain)
    try:
        probe.wait_for_player(proc, list(TYPES))
        assert probe.got == []  # start paused
        assert probe.call("resume").success
        code, out = probe.wait_exit(proc)
    finally:
        probe.close()
    assert code == 0, out
    assert "playing" in out and "4 topics" in out
    # every recorded message, byte for byte, in recorded order (per topic as delivered, and globally as sent)
    for topic in TYPES:
        assert [d for t, d, _, _ in probe.got if t == topic] == [d for t, _, d in recorded if t == topic], topic
    assert _by_send_time(probe.got) == [(t, d) for t, _, d in recorded]
    pts = sorted(_arrivals(probe.got, recorded))
    span = (pts[-1][0] - pts[0][0]) / rate  # the bag span at this rate: 2 s / rate
    # the wall span first -> last delivered is that within 5 %
    drift = _drift(pts, rate)
    print(f"replay at rate {rate:g}: wall span = bag span / rate {100 * drift / span:+.2f} %")
    assert abs(drift) < 0.05 * span, (drift, span, "first to last:", pts[-1][1] - pts[0][1])


def test_pause_resume_seek_and_set_rate(bag):
    path, recorded = bag
    domain = _domain()
    proc = spawn_cli(domain, path, "--start-paused")
    probe = Probe(domain)
    order = [(t, d) for t, _, d in recorded]
    times = [tt for _, tt, _ in recorded]

    def first_at(t_ns):
        return next(i for i, t in enumerate(times) if t >= t_ns)

    try:
        probe.wait_for_player(proc, list(TYPES))
        probe.spin(0.3)
        assert probe.got == []  # started paused: nothing

        assert probe.call("resume").success
        probe.spin(0.5)
        r = probe.call("pause")
        paused_at = time.time_ns()  # the pause took effect before this
        assert r.success and "paused" in r.message
        probe.spin(0.4)
        assert [g for g in probe.got if g[2] > paused_at] == []  # nothing sent while paused
        n1 = len(probe.got)
        assert 50 < n1 < len(recorded) / 2
        assert _by_send_time(probe.got) == order[:n1]  # from the start, none skipped, none repeated

        # seek while paused: stays paused; after resume the next message is the first at or after that time
        target = T0 + 1_201 * MS
        r = probe.call("seek", time=rn.clock_message(target).clock)
        assert r.success and r.message == ""
        probe.spin(0.3)
        assert len(probe.got) == n1
        assert probe.call("toggle_paused").success  # resumes
        probe.spin(0.3)
        assert probe.call("pause").success
        probe.spin(0.1)
        j = first_at(target)
        after = _by_send_time(probe.got[n1:])
        assert len(after) > 20 and after == order[j:j + len(after)]

        # a bad rate and a time outside the bag are refused, and change nothing
        assert not probe.call("set_rate", rate=0.0).success
        assert not probe.call("set_rate", rate=float("nan")).success
        r = probe.call("seek", time=rn.clock_message(T0 + 10_000 * MS).clock)
        assert not r.success and "outside" in r.message
        # backwards, faster: from 0.5 s to the end at rate 3
        n2 = len(probe.got)
        target = T0 + 500 * MS
        assert probe.call("seek", time=rn.clock_message(target).clock).success
        r = probe.call("set_rate", rate=3.0)
        assert r.success and r.message == ""
        assert probe.call("resume").success
        code, out = probe.wait_exit(proc)
    finally:
        probe.close()
    assert code == 0, out
    j = first_at(target)
    tail = sorted(probe.got[n2:], key=lambda g: g[2])
    assert [(t, d) for t, d, _, _ in tail] == order[j:]
    # the player sent the rest at 3x
    sent = [(times[j + i], g[2]) for i, g in enumerate(tail)]
    span = (sent[-1][0] - sent[0][0]) / 3.0
    assert abs(_drift(sent, 3.0)) < 0.05 * span


def test_topics_start_offset_loop_clock_and_qos(bag):
    path, recorded = bag
    domain = _domain()
    proc = spawn_cli(domain, path, "--topics", "strain_gauges", "/status", "/clock", "--start-offset", "1.5",
                     "--loop", "--clock", "50", "--start-paused")
    probe = Probe(domain, use_sim_time=True)
    try:
        probe.wait_for_player(proc, ["/strain_gauges", "/status", "/clock"])
        assert probe.node.count_publishers("/beam/poses") == 0  # not selected: not even advertised
        assert probe.node.count_publishers("/clock") == 1  # one clock: the recorded one is not replayed
        (status,) = probe.node.get_publishers_info_by_topic("/status")
        assert status.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL  # as recorded
        assert status.qos_profile.reliability == ReliabilityPolicy.RELIABLE
        (gauges,) = probe.node.get_publishers_info_by_topic("/strain_gauges")
        assert gauges.qos_profile.durability == DurabilityPolicy.VOLATILE
        # paused: the clock still ticks, at the start time (bag start + offset)
        n = len(probe.got)
        probe.spin(0.4)
        paused = [g[2] for g in probe.got[n:] if g[0] == "/clock"]
        # 50 Hz x 0.4 s = 20, give or take the window's edges and a loaded machine's late wake-ups
        assert 8 <= len(paused) <= 24
        # the player's own send times: 20 ms apart, within what a loaded machine's scheduling gives
        # (measured under two CPU-burning jobs: a 21.3 ms median)
        assert 10 * MS <= statistics.median(b - a for a, b in zip(paused, paused[1:])) <= 60 * MS
        clocks = [g for g in probe.got if g[0] == "/clock"]
        assert {c[1] for c in clocks} == {wire(serialize_message(rn.clock_message(T0 + 1_500 * MS)))}
        assert [g for g in probe.got if g[0] != "/clock"] == []
        assert probe.node.get_clock().now().nanoseconds == T0 + 1_500 * MS  # a use_sim_time node follows it
        n0 = len(probe.got)
        assert probe.call("resume").success
        probe.spin(1.4)  # the 0.5 s left, about 2.8 times
        proc.send_signal(signal.SIGINT)
        code, out = probe.wait_exit(proc)
    finally:
        probe.close()
    assert code == 130 and "Traceback" not in out, out
    got = probe.got[n0:]
    sel = [(t, d) for t, tt, d in recorded if t in ("/strain_gauges", "/status") and tt >= T0 + 1_500 * MS]
    played = [(t, d) for t, d, _, _ in sorted(got, key=lambda g: g[2]) if t != "/clock"]
    assert len(played) >= 2 * len(sel)
    for k in range(0, len(played), len(sel)):  # from the offset to the end, again and again
        assert played[k:k + len(sel)] == sel[:len(played) - k]
    ticks = [deserialize_message(d, Clock).clock for t, d, _, _ in got if t == "/clock"]
    ns = [c.sec * 1_000_000_000 + c.nanosec for c in ticks]
    end = recorded[-1][1]  # the bag's last log time
    assert [t for t in ns if not T0 + 1_500 * MS <= t <= end] == []  # bag times of the played part
    assert any(b < a for a, b in zip(ns, ns[1:]))  # it went back at the loop
    # 50 Hz by the player's send times (not the recorded 100 Hz), over the whole played part
    sent = sorted(g[2] for g in got if g[0] == "/clock")
    assert statistics.median(b - a for a, b in zip(sent, sent[1:])) == pytest.approx(20 * MS, rel=0.05)
    # never faster than 50 Hz (the recorded 100 Hz would be); slower only where a loaded machine held the
    # player back (seen: 36 Hz on average with the suite's two workers and other jobs beside it), so the
    # lower bounds say only that it kept ticking
    assert (len(sent) - 1) / ((sent[-1] - sent[0]) * 1e-9) <= 50.0 * 1.1
    assert 1.4 * 50 * 0.3 <= len(ns) <= 1.4 * 50 * 1.2


@pytest.mark.parametrize("argv, words", [
    (["/nonexistent/bag"], "no such bag"),
    (["{garbage}"], "cannot read bag"),
    (["{bag}", "--topics", "/nope"], "/nope not in bag"),
    (["{bag}", "--rate", "0"], "positive"),
    (["{bag}", "--rate", "fast"], "expected a number"),
    (["{bag}", "--start-offset", "-1"], "non-negative"),
    (["{bag}", "--start-offset", "9"], "past the end"),
    (["{bag}", "--clock", "0"], "positive"),
])
def test_bad_input_is_one_line_exit_2(bag, tmp_path, capsys, argv, words):
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not an mcap file at all" * 10)
    argv = [a.format(bag=bag[0], garbage=garbage) for a in argv]
    assert cli.main(["replay", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("strainbeam: error:") and words in err, err


def test_bad_input_in_a_real_process(bag):
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "replay", bag[0], "--topics", "/nope"],
                       env=_env(_domain()), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "not in bag" in r.stderr and "/strain_gauges" in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.ros.replay_node", "--ros-args", "-p", "bag:=/nope"],
                       env=_env(_domain()), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "no such bag" in r.stdout and "Traceback" not in r.stdout + r.stderr


def test_timeline_re_anchors_so_bag_time_is_continuous():
    tl = rn.Timeline(bag_ns=1_000, wall_ns=0, rate=2.0)
    assert tl.bag_at(500) == 2_000 and tl.wall_of(3_000) == 1_000
    tl.pause(500)
    assert tl.bag_at(10_000) == 2_000  # frozen while paused
    tl.resume(10_000)
    assert tl.bag_at(10_000) == 2_000 and tl.wall_of(2_400) == 10_200  # the gap left is kept, not the pause
    tl.set_rate(0.5, 10_200)
    assert tl.bag_at(10_200) == 2_400 and tl.wall_of(2_500) == 10_400
    # due times come from the anchor, not from the previous publish: lateness does not add up
    assert [tl.wall_of(2_400 + 100 * k) for k in range(4)] == [10_200, 10_400, 10_600, 10_800]


def test_qos_from_the_recorded_offers():
    one = qos_yaml([qos_profile(history="keep_last", depth=3, reliability="best_effort",
                                durability="transient_local", deadline={"sec": 1, "nsec": 5})])
    q = rn.qos_from_offered(one)
    assert (q.history, q.depth, q.reliability, q.durability) == (
        HistoryPolicy.KEEP_LAST, 3, ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.TRANSIENT_LOCAL)
    assert q.deadline.nanoseconds == 1_000_000_005
    # as discovery reports it (history unknown, depth 0) -> a publisher that can exist: keep last 10
    q = rn.qos_from_offered(qos_yaml([qos_profile()]))
    assert (q.history, q.depth, q.reliability) == (HistoryPolicy.KEEP_LAST, 10, ReliabilityPolicy.RELIABLE)
    # older bags wrote integers: 2 = best effort, 1 = transient local
    q = rn.qos_from_offered("- {history: 1, depth: 4, reliability: 2, durability: 1}")
    assert (q.depth, q.reliability, q.durability) == (4, ReliabilityPolicy.BEST_EFFORT,
                                                      DurabilityPolicy.TRANSIENT_LOCAL)
    # publishers that differed: reliable/latched only if all were
    mixed = qos_yaml([qos_profile(durability="transient_local", depth=2),
                      qos_profile(reliability="best_effort", durability="transient_local", depth=7)])
    q = rn.qos_from_offered(mixed)
    assert (q.depth, q.reliability, q.durability) == (7, ReliabilityPolicy.BEST_EFFORT,
                                                      DurabilityPolicy.TRANSIENT_LOCAL)
    assert rn.qos_from_offered(None).reliability == ReliabilityPolicy.RELIABLE


def test_a_controller_re_runs_against_a_recorded_flight(tmp_path):
    """The documented recipe: replay the gauge with --clock into the example controller on sim time;
    it answers every recorded reading, with the recorded stamp and the law's deflection."""
    import math

    from sensor_msgs.msg import JointState

    from strainbeam_ros.control import strain_feedback as sf

    path = tmp_path / "flight"
    readings = []  # (stamp ns, strain)
    with BagWriter(path) as bag:
        bag.add_topic("/strain_gauges/root_torsion", "strainbeam_msgs/msg/StrainGauge")
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(101):
            t = T0 + k * 10 * MS
            eps = 3e-4 + 4e-3 * math.sin(2 * math.pi * 1.3 * k * 0.01)  # drives the flap past its limits
            bag.write("/strain_gauges/root_torsion", t,
                      serialize_message(_stamp(StrainGauge(name="root_torsion", strain=eps, true_strain=eps,
                                                           valid=True), t)))
            bag.write("/clock", t, serialize_message(rn.clock_message(t)))
            readings.append((t, eps))
    domain = _domain()
    _spawn(domain, [sys.executable, "-m", "strainbeam_ros.ros.controller_node", "--ros-args", "-p",
                    "gauge:=root_torsion", "-p", "use_sim_time:=true"])
    probe = Probe(domain, topics=())
    commands = []
    probe.node.create_subscription(JointState, "/control_surfaces/command", commands.append, 1000)
    try:
        probe.spin_until(lambda: probe.node.count_subscribers("/strain_gauges/root_torsion") >= 1
                         and probe.node.count_publishers("/control_surfaces/command") >= 1, what="the controller")
        # handshake: a reading of our own, stamped before the flight, until its answer comes back, so
        # the controller's command publisher has matched us (repeating it leaves the law's state as is:
        # same stamp, same strain, zero command)
        pre = _stamp(StrainGauge(name="root_torsion", strain=3e-4, true_strain=3e-4, valid=True), T0 - 10 * MS)
        gauge_pub = probe.node.create_publisher(StrainGauge, "/strain_gauges/root_torsion", 10)
        t_end = time.monotonic() + 30
        while not commands and time.monotonic() < t_end:
            gauge_pub.publish(pre)  # again until answered: a publish before the match is lost
            probe.ex.spin_once(timeout_sec=0.1)
        assert commands, "the controller never answered"
        # the player holds the first reading until the controller has matched it
        player = spawn_cli(domain, str(path), "--topics", "/strain_gauges/root_torsion", "--clock",
                           "--wait-for-subscribers", "1")
        code, out = probe.wait_exit(player)
        assert code == 0, out
        flight = lambda: [c for c in commands if c.header.stamp.sec * 1_000_000_000 + c.header.stamp.nanosec >= T0]
        probe.spin_until(lambda: len(flight()) >= len(readings), timeout=10.0, what="every command")
    finally:
        probe.close()
    assert {c.header.stamp.sec * 1_000_000_000 + c.header.stamp.nanosec for c in commands[:-len(readings)]} == {T0 - 10 * MS}
    commands = commands[-len(readings):]
    assert [c.header.stamp.sec * 1_000_000_000 + c.header.stamp.nanosec for c in commands] == [t for t, _ in readings]
    state, expected = sf.update(sf.StrainGains(), sf.WashoutState(), (T0 - 10 * MS) / 1e9, 3e-4)[0], []
    for t, eps in readings:
        state, delta = sf.update(sf.StrainGains(), state, t / 1e9, eps)
        expected.append(delta)
    assert [c.position[0] for c in commands] == pytest.approx(expected, abs=1e-15)
    assert any(abs(d) > 1e-3 for d in expected)  # the law did act
    # independently of the law's code: -K (eps - eps_bar) reaches +-0.4 rad here, and the commands
    # stop at the documented 0.2 rad limit on both sides
    pos = [c.position[0] for c in commands]
    assert max(pos) == 0.2 and min(pos) == -0.2
    assert sum(p == 0.2 for p in pos) >= 5 and sum(p == -0.2 for p in pos) >= 5
