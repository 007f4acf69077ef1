"""Bag player node: republishes a recorded rosbag2 (MCAP) bag with its recorded timing.

As `ros2 bag play`: the recorded CDR bytes go out unchanged (`publish(bytes)`, no decode),
one publisher per recorded topic with its recorded type and the QoS it was offered with,
scheduled on the log time.  Node name `strainbeam_player`.

Services (as rosbag2's player):
  ~/pause, ~/resume, ~/toggle_paused   std_srvs/Trigger
  ~/set_rate                           strainbeam_msgs/SetRate  (rate > 0)
  ~/seek                               strainbeam_msgs/Seek     (bag time to continue from)
Parameters (PARAMETERS below): bag, rate, loop, start_offset (s of bag time skipped),
topics (selection; empty = all), clock (Hz of /clock from the bag time; 0 = none),
start_paused, delay (s of wall time before playing), wait_for_subscribers (hold the first
message until every played topic has this many subscribers).  Run it as
`strainbeam replay BAG ...` or `python -m strainbeam_ros.ros.replay_node --ros-args -p bag:=BAG ...`.

Timing: a message of log time t is due at wall time wall0 + (t - bag0) / rate on the
monotonic clock, where (bag0, wall0) is an anchor set at start and again on every resume,
seek, rate change and loop; publishing late never shifts later messages.  A gap of more than
`max_gap` s of bag time between two messages (a message logged far from the others) is not
waited for: the player says so in one line and goes on with the next message, so any bag ends.
With `clock`, /clock is made from the bag time and a recorded /clock topic is not replayed
(one clock, which follows pause, seek and rate).
"""
from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
import yaml
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from strainbeam_msgs.srv import Seek, SetRate

from ..io.bag import bag_info, missing_files_message, read_messages
from . import messages

CLOCK_TOPIC = "/clock"

PARAMETERS = {
    "bag": "",
    "rate": 1.0,
    "loop": False,
    "start_offset": 0.0,  # s of bag time skipped at the start
    "topics": [""],  # selection; [""] = every recorded topic
    "clock": 0.0,  # Hz; 0: no /clock
    "start_paused": False,
    "delay": 0.0,  # s of wall time before playing (lets late subscribers match)
    "wait_for_subscribers": 0,  # hold the first message until each played topic has this many
    "max_gap": 60.0,  # s of bag time: a longer gap between two messages is skipped, not waited for (0: never)
}
ABSURD_SPAN_S = 1e6  # s of bag time (11.6 days): a simulation's bag that long was stamped wrong somewhere


class ReplayError(Exception):
    """A bag, topic or option that cannot be played (one line for the user)."""


# --------------------------------------------------------------------------------------
# what to play
# --------------------------------------------------------------------------------------

@dataclass
class Track:
    topic: str
    type_name: str
    qos: QoSProfile
    count: int


@dataclass
class Plan:
    path: str
    tracks: dict  # topic -> Track, the topics to publish
    bag_start_ns: int  # first log time in the bag (any topic)
    bag_end_ns: int  # last log time in the bag
    start_ns: int  # where playing starts (bag start + start offset)
    clock_hz: float
    clock_qos: QoSProfile
    clock_replaced: bool  # the bag has /clock and the generated clock stands in for it
    skipped: list  # (topic, reason) of recorded topics that cannot be published here
    missing: list = field(default_factory=list)  # files metadata.yaml lists that are not in the folder

    @property
    def messages(self) -> int:
        return sum(t.count for t in self.tracks.values())


def _check_number(name: str, value: float, positive: bool) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ReplayError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (positive and x == 0):
        raise ReplayError(f"{name} must be a {'positive' if positive else 'non-negative'} number, got {value!r}")
    return x


def message_class(type_name: str):
    """The Python class of a recorded type name; ReplayError when it is not usable here."""
    try:
        return messages.message_class(type_name)
    except messages.UnknownMessageType as e:
        raise ReplayError(str(e)) from None


def _policy(enum, value, default):
    """An rclpy QoS policy from a recorded value: a name (Jazzy bags) or its integer (older bags).

    Discovery does not announce some policies (rosbag2 records history `unknown`), and a
    publisher cannot be created with unknown or best-available ones: those get the default.
    """
    try:
        p = enum[value.strip().upper()] if isinstance(value, str) else enum(int(value))
    except (KeyError, ValueError, TypeError, AttributeError):
        return default
    return default if p.name in ("UNKNOWN", "SYSTEM_DEFAULT", "BEST_AVAILABLE") else p


_INFINITE_S = 9223372036  # rosbag2 writes "infinite" as sec 9223372036, nsec 854775807


def _duration(d) -> Duration | None:
    if not isinstance(d, dict):
        return None
    sec, nsec = int(d.get("sec", 0)), int(d.get("nsec", 0))
    if sec >= _INFINITE_S or (sec == 0 and nsec == 0):
        return None  # unset = infinite: keep rclpy's default
    return Duration(seconds=sec, nanoseconds=nsec)


def _one_qos(p: dict) -> QoSProfile:
    q = QoSProfile(depth=10)
    q.history = _policy(HistoryPolicy, p.get("history"), HistoryPolicy.KEEP_LAST)
    depth = int(p.get("depth") or 0)
    q.depth = depth if depth > 0 else 10
    q.reliability = _policy(ReliabilityPolicy, p.get("reliability"), ReliabilityPolicy.RELIABLE)
    q.durability = _policy(DurabilityPolicy, p.get("durability"), DurabilityPolicy.VOLATILE)
    q.liveliness = _policy(LivelinessPolicy, p.get("liveliness"), LivelinessPolicy.SYSTEM_DEFAULT)
    for field in ("deadline", "lifespan", "liveliness_lease_duration"):
        d = _duration(p.get(field))
        if d is not None:
            setattr(q, field, d)
    q.avoid_ros_namespace_conventions = bool(p.get("avoid_ros_namespace_conventions", False))
    return q


def qos_from_offered(text: str | None) -> QoSProfile:
    """The QoS to publish a recorded topic with, from its `offered_qos_profiles` YAML.

    One recorded publisher (or several alike): its profile.  Several that differ: as rosbag2,
    reliable only if all were, transient-local only if all were, the largest depth.
    No record: reliable, volatile, keep last 10.
    """
    try:
        profiles = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        profiles = None
    if isinstance(profiles, dict):
        profiles = [profiles]
    profiles = [p for p in (profiles or []) if isinstance(p, dict)]
    if not profiles:
        return QoSProfile(depth=10)
    qs = [_one_qos(p) for p in profiles]
    if all(q == qs[0] for q in qs):
        return qs[0]
    q = QoSProfile(depth=max(x.depth for x in qs))
    q.reliability = (ReliabilityPolicy.RELIABLE if all(x.reliability == ReliabilityPolicy.RELIABLE for x in qs)
                     else ReliabilityPolicy.BEST_EFFORT)
    q.durability = (DurabilityPolicy.TRANSIENT_LOCAL
                    if all(x.durability == DurabilityPolicy.TRANSIENT_LOCAL for x in qs) else DurabilityPolicy.VOLATILE)
    return q


def _normalize(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def plan(bag: str, topics=(), start_offset: float = 0.0, rate: float = 1.0, clock_hz: float = 0.0) -> Plan:
    """Check the bag and the options, and say what will be played (ReplayError if it cannot)."""
    _check_number("rate", rate, positive=True)
    offset_s = _check_number("start offset", start_offset, positive=False)
    clock_hz = _check_number("clock rate", clock_hz, positive=False)
    if not bag:
        raise ReplayError("no bag given")
    if not Path(bag).exists():
        raise ReplayError(f"no such bag: {bag}")
    try:
        info = bag_info(bag)
    except Exception as e:  # any reader failure is the user's unreadable file: one line, not a traceback
        raise ReplayError(f"cannot read bag {bag}: {' '.join(str(e).split()) or type(e).__name__}") from None
    recorded = {t.topic: t for t in info.topics}
    if not recorded or not info.message_count:
        raise ReplayError(f"bag {bag} has no messages")
    # names match both ways, as the graph resolves them: `AAA` and `/AAA` are the same topic whether the
    # bag stores it relative (other recorders) or absolute (rosbag2, ours); the bag's own spelling is used
    by_name = {_normalize(name): name for name in recorded}
    given = [t for t in topics if t]
    unknown = [t for t in given if _normalize(t) not in by_name]
    wanted = list(dict.fromkeys(by_name[_normalize(t)] for t in given if _normalize(t) in by_name))
    if unknown:
        raise ReplayError(f"topic{'s' if len(unknown) > 1 else ''} {', '.join(unknown)} not in bag {bag} "
                          f"(it has {', '.join(sorted(recorded))})")
    selected = wanted or sorted(recorded)
    tracks, skipped = {}, []
    for name in selected:
        t = recorded[name]
        if clock_hz and name == CLOCK_TOPIC:
            continue  # the generated clock replaces it
        try:
            message_class(t.type_name)
        except ReplayError as e:
            if wanted:
                raise
            skipped.append((name, str(e)))
            continue
        tracks[name] = Track(name, t.type_name, qos_from_offered(t.offered_qos_profiles), int(t.message_count))
    clock_replaced = bool(clock_hz) and CLOCK_TOPIC in selected
    if not tracks and not clock_hz:
        raise ReplayError(f"nothing to play in bag {bag}" + (f": {skipped[0][1]}" if skipped else ""))
    start, end = int(info.start_ns), int(info.end_ns)
    start_ns = start + round(offset_s * 1e9)
    if start_ns > end:
        raise ReplayError(f"start offset {offset_s:g} s is past the end of the bag ({(end - start) / 1e9:g} s long)")
    clock_qos = qos_from_offered(recorded[CLOCK_TOPIC].offered_qos_profiles) if clock_replaced else QoSProfile(depth=10)
    return Plan(str(bag), tracks, start, end, start_ns, clock_hz, clock_qos, clock_replaced, skipped,
                list(info.missing_files))


# --------------------------------------------------------------------------------------
# timing
# --------------------------------------------------------------------------------------

class Timeline:
    """Bag time against monotonic wall time: bag time `bag0` was at wall time `wall0`, advancing at `rate`.

    Every change re-anchors at the current bag time, so the bag time is continuous across
    pause, resume and rate changes, and due times are absolute (late publishing does not add up).
    """

    def __init__(self, bag_ns: int, wall_ns: int, rate: float = 1.0, paused: bool = False):
        self.bag0, self.wall0, self.rate, self.paused = int(bag_ns), int(wall_ns), float(rate), paused

    def bag_at(self, wall_ns: int) -> int:
        if self.paused:
            return self.bag0
        return self.bag0 + round((wall_ns - self.wall0) * self.rate)

    def wall_of(self, bag_ns: int) -> int:
        """When (monotonic ns) bag time `bag_ns` is due while playing."""
        return self.wall0 + round((bag_ns - self.bag0) / self.rate)

    def anchor(self, bag_ns: int, wall_ns: int) -> None:
        self.bag0, self.wall0 = int(bag_ns), int(wall_ns)

    def pause(self, wall_ns: int) -> None:
        self.anchor(self.bag_at(wall_ns), wall_ns)
        self.paused = True

    def resume(self, wall_ns: int) -> None:
        self.anchor(self.bag0 if self.paused else self.bag_at(wall_ns), wall_ns)
        self.paused = False

    def set_rate(self, rate: float, wall_ns: int) -> None:
        self.anchor(self.bag_at(wall_ns), wall_ns)
        self.rate = float(rate)


def _close(it) -> None:
    close = getattr(it, "close", None)  # a generator holds the bag file open until closed
    if close is not None:
        close()


def clock_message(ns: int) -> Clock:
    """/clock at bag time `ns`."""
    c = Clock()
    c.clock.sec, c.clock.nanosec = divmod(int(ns), 1_000_000_000)
    return c


# --------------------------------------------------------------------------------------
# the node
# --------------------------------------------------------------------------------------

class PlayerNode(Node):
    def __init__(self, **overrides):
        super().__init__("strainbeam_player")
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, overrides.get(name, default))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.plan = plan(p["bag"], [t for t in p["topics"] if t], p["start_offset"], p["rate"], p["clock"])
        self.loop = bool(p["loop"])
        self.delay_s = _check_number("delay", p["delay"], positive=False)
        self.wait_for = int(p["wait_for_subscribers"])
        self.max_gap_ns = round(_check_number("max_gap", p["max_gap"], positive=False) * 1e9)
        self.gaps_skipped = 0
        if self.wait_for < 0:
            raise ReplayError(f"wait_for_subscribers must be >= 0, got {self.wait_for}")
        for topic, reason in self.plan.skipped:
            self.get_logger().warning(f"not replaying {topic}: {reason}")
        if self.plan.missing:
            self.get_logger().warning(missing_files_message(self.plan.path, self.plan.missing))
        span = (self.plan.bag_end_ns - self.plan.bag_start_ns) / 1e9
        if span > ABSURD_SPAN_S:
            self.get_logger().warning(
                f"bag {self.plan.path} spans {span:.6g} s of bag time, which looks absurd (a message logged "
                f"far from the others?): gaps over {self.max_gap_ns / 1e9:g} s are skipped"
                if self.max_gap_ns else f"bag {self.plan.path} spans {span:.6g} s of bag time, which looks absurd")
        self.pubs = {t.topic: self.create_publisher(message_class(t.type_name), t.topic, t.qos)
                     for t in self.plan.tracks.values()}
        self.pub_clock = (self.create_publisher(Clock, CLOCK_TOPIC, self.plan.clock_qos)
                          if self.plan.clock_hz else None)
        self.create_service(Trigger, "~/pause", self._trigger(lambda now: self.timeline.pause(now), "paused"))
        self.create_service(Trigger, "~/resume", self._trigger(lambda now: self.timeline.resume(now), "playing"))
        self.create_service(Trigger, "~/toggle_paused", self._trigger(self._toggle, None))
        self.create_service(SetRate, "~/set_rate", self._on_set_rate)
        self.create_service(Seek, "~/seek", self._on_seek)
        self.timeline = Timeline(self.plan.start_ns, time.monotonic_ns(), float(p["rate"]),
                                 paused=bool(p["start_paused"]))
        self.published = 0  # messages sent (all passes)
        self.failed: str | None = None
        self.done = threading.Event()
        self._cond = threading.Condition()
        self._seek_to: int | None = None
        self._stopping = False
        self._thread = threading.Thread(target=self._play, name="strainbeam_player", daemon=True)

    # services (executor thread); each change wakes the playing thread so it re-plans its wait

    def _trigger(self, action, text):
        def cb(request, response):
            with self._cond:
                action(time.monotonic_ns())
                self._cond.notify_all()
                state = text or ("paused" if self.timeline.paused else "playing")
                at = self.timeline.bag_at(time.monotonic_ns())
                response.success, response.message = True, f"{state} at bag time {at / 1e9:.6g} s"
            return response
        return cb

    def _toggle(self, now):
        (self.timeline.resume if self.timeline.paused else self.timeline.pause)(now)

    def _on_set_rate(self, request, response):
        r = float(request.rate)
        if not (math.isfinite(r) and r > 0):
            response.success, response.message = False, f"rate must be positive, got {request.rate}"
            return response
        with self._cond:
            self.timeline.set_rate(r, time.monotonic_ns())
            self._cond.notify_all()
        response.success, response.message = True, ""
        return response

    def _on_seek(self, request, response):
        t = int(request.time.sec) * 1_000_000_000 + int(request.time.nanosec)
        pl = self.plan
        if not pl.bag_start_ns <= t <= pl.bag_end_ns:
            response.success = False
            response.message = (f"time {t} ns is outside the bag [{pl.bag_start_ns}, {pl.bag_end_ns}] ns")
            return response
        with self._cond:
            self._seek_to = t
            self.timeline.anchor(t, time.monotonic_ns())
            self._cond.notify_all()
        response.success, response.message = True, ""
        return response

    # the playing thread

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        self._thread.join(timeout=5.0)

    def _open(self, start_ns: int):
        # missing files of a split bag were reported once, at the start
        return read_messages(self.plan.path, topics=list(self.plan.tracks), start_ns=start_ns, warn_missing=False)

    def _play(self) -> None:
        try:
            self._play_loop()
        except Exception as e:  # the context went away under us (Ctrl-C) or the bag broke mid-way
            if not self._stopping and rclpy.ok(context=self.context):
                self.failed = f"{type(e).__name__}: {e}"
        finally:
            self.done.set()

    def _play_loop(self) -> None:
        pl, tl, cond = self.plan, self.timeline, self._cond
        it = self._open(pl.start_ns) if pl.tracks else iter(())
        pending = next(it, None)  # read ahead: opening the file is not on the first message's time
        if self.delay_s:
            with cond:
                cond.wait_for(lambda: self._stopping, timeout=self.delay_s)
        if self.wait_for:
            # DDS drops what is sent before a subscriber has matched: wait for them (the
            # subscribers discovering us is not enough, we must have discovered them)
            pubs = list(self.pubs.values()) or [self.pub_clock]
            while not self._stopping and any(p.get_subscription_count() < self.wait_for for p in pubs):
                with cond:
                    cond.wait(timeout=0.02)  # matching raises no event here: poll
        with cond:
            if self._stopping:
                return
            if not tl.paused:
                tl.anchor(tl.bag0, time.monotonic_ns())  # the bag (or a seek's time) starts now
        period = round(1e9 / pl.clock_hz) if pl.clock_hz else 0
        next_tick = time.monotonic_ns()
        last = None  # log time of the latest message published (this pass)
        while True:
            # one decision per pass under the lock, publishing included, so that a message is
            # never sent after a pause (or seek) has been answered
            with cond:
                if self._stopping:
                    return
                now = time.monotonic_ns()
                if self._seek_to is not None:
                    last = None
                    _close(it)
                    it = self._open(self._seek_to) if pl.tracks else iter(())
                    # read ahead now (while paused, too): finding the place in the file is
                    # not on the time of the first message after the seek
                    self._seek_to, pending = None, next(it, None)
                if period and now >= next_tick:
                    self.pub_clock.publish(clock_message(min(tl.bag_at(now), pl.bag_end_ns)))
                    next_tick += period
                    if next_tick <= now:  # fell behind (or was paused long): no burst of stale ticks
                        next_tick = now + period
                if tl.paused:
                    cond.wait(timeout=(next_tick - now) / 1e9 if period else None)
                    continue
                if pending is None:
                    pending = next(it, None)
                    if pending is None:
                        # the selection may end before the bag does: the bag's end is the end
                        # (so a loop lasts the bag's duration and the clock runs to the end)
                        if self._gap(last, pl.bag_end_ns, now):
                            last = pl.bag_end_ns
                        end = tl.wall_of(pl.bag_end_ns)
                        if now < end:
                            wake = min(end, next_tick) if period else end
                            cond.wait(timeout=(wake - now) / 1e9)
                            continue
                        if not self.loop:
                            return
                        # again from the start (offset), due when the end was
                        _close(it)
                        it = self._open(pl.start_ns) if pl.tracks else iter(())
                        tl.anchor(pl.start_ns, end)
                        last = None
                        continue
                self._gap(last, pending.log_time_ns, now)
                due = tl.wall_of(pending.log_time_ns)
                if now >= due:
                    self.pubs[pending.topic].publish(pending.data)
                    self.published += 1
                    last = pending.log_time_ns
                    pending = None
                    continue
                wake = min(due, next_tick) if period else due
                cond.wait(timeout=(wake - now) / 1e9)

    def _gap(self, last: int | None, t: int, now: int) -> bool:
        """Bag time `t` more than max_gap after the latest message published: it is due now (one line)."""
        if last is None or not self.max_gap_ns or t - last <= self.max_gap_ns:
            return False
        if self.timeline.bag_at(now) >= t:
            return False
        self.gaps_skipped += 1
        self.timeline.anchor(t, now)
        self.get_logger().warning(f"skipping {(t - last) / 1e9:.6g} s of bag time without messages "
                                  f"(from {last / 1e9:.6g} s to {t / 1e9:.6g} s)")
        return True

    def flush(self, timeout_s: float = 1.0) -> None:
        """Give reliable subscribers the last messages before the process ends."""
        for pub in self.pubs.values():
            try:
                pub.wait_for_all_acked(Duration(seconds=timeout_s))
            except Exception:  # best effort publishers, or a context already shut down
                pass


def describe(pl: Plan, rate: float, loop: bool) -> str:
    """One line: what is being played."""
    span = (pl.bag_end_ns - pl.start_ns) / 1e9
    clock = ""
    if pl.clock_hz:
        clock = f", /clock at {pl.clock_hz:g} Hz" + (" (instead of the recorded /clock)" if pl.clock_replaced else "")
    missing = f"; {missing_files_message(pl.path, pl.missing)}" if pl.missing else ""
    return (f"playing {pl.path}: {len(pl.tracks)} topic{'s' if len(pl.tracks) != 1 else ''}, {pl.messages} messages, "
            f"{span:.6g} s of bag time at rate {rate:g}{' (loop)' if loop else ''}{clock}{missing}")


def spin(node: PlayerNode) -> int:
    """Play to the end (or until interrupted) while serving the services; the exit code."""
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    node.start()
    try:
        while not node.done.is_set():
            ex.spin_once(timeout_sec=0.05)
        node.flush()
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        node.stop()
        ex.remove_node(node)
    if node.failed:
        node.get_logger().error(f"playback stopped: {node.failed}")
        return 1
    return 0


def main(args=None):
    rclpy.init(args=args)
    try:
        try:
            node = PlayerNode()
        except ReplayError as e:
            print(f"strainbeam replay_node: error: {e}", flush=True)
            return 2
        p = node.plan
        print(describe(p, node.timeline.rate, node.loop), flush=True)
        try:
            return spin(node)
        finally:
            node.destroy_node()
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    import sys

    sys.exit(main())
