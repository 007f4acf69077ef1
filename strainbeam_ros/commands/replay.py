"""`strainbeam replay BAG`: play a recorded bag into the ROS graph, as `ros2 bag play` does.

    strainbeam replay BAG [--rate R] [--loop] [--start-offset S] [--topics T ...] [--clock [HZ]]
                          [--start-paused] [--delay D] [--wait-for-subscribers N] [--ros-args ...]

The player is the node in ros/replay_node.py (`strainbeam_player`, services ~/pause, ~/resume,
~/toggle_paused, ~/set_rate, ~/seek); this module only parses options and reports bad input
as one line.  rclpy is imported only when the command runs.
"""
from __future__ import annotations

import argparse
import math

from . import CommandError, port_number

DEFAULT_CLOCK_HZ = 100.0  # as `ros2 bag play --clock`


def _number(positive: bool):
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(x) or x < 0 or (positive and x == 0):
            raise argparse.ArgumentTypeError(f"must be a {'positive' if positive else 'non-negative'} number, "
                                             f"got {text!r}")
        return x
    return parse


def _count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {n}")
    return n


def _foxglove_bridge(port: int):
    """The Foxglove bridge (ros/foxglove_bridge.py) as a process beside the player, same ROS domain."""
    import subprocess
    import sys

    return subprocess.Popen([sys.executable, "-m", "strainbeam_ros.ros.foxglove_bridge", "--ros-args", "-p",
                             f"port:={port}", "-p", "scan_period:=0.2"], start_new_session=True)


def add_parser(sub) -> None:
    sp = sub.add_parser("replay", help="republish a recorded bag with its recorded timing (pause/resume/seek "
                                       "services, /clock from the bag)")
    sp.add_argument("bag", metavar="BAG", help="bag folder (metadata.yaml + .mcap) or a .mcap file")
    sp.add_argument("--rate", type=_number(True), default=1.0, metavar="R",
                    help="bag seconds per wall second (default 1)")
    sp.add_argument("--loop", action="store_true", help="start again from the start (offset) at the end")
    sp.add_argument("--start-offset", type=_number(False), default=0.0, metavar="S",
                    help="skip the first S seconds of bag time")
    sp.add_argument("--topics", nargs="+", default=[], metavar="T", help="play only these topics")
    sp.add_argument("--clock", type=_number(True), nargs="?", const=DEFAULT_CLOCK_HZ, default=0.0, metavar="HZ",
                    help=f"publish /clock from the bag time at HZ (default {DEFAULT_CLOCK_HZ:g}); a recorded "
                         "/clock is then not replayed")
    sp.add_argument("--start-paused", action="store_true", help="wait for ~/resume (or ~/toggle_paused)")
    sp.add_argument("--delay", type=_number(False), default=0.0, metavar="D",
                    help="wait D wall seconds before playing (lets subscribers match)")
    sp.add_argument("--wait-for-subscribers", type=_count, default=0, metavar="N",
                    help="hold the first message until every played topic has N subscribers (a controller "
                         "under test that starts later misses nothing)")
    sp.add_argument("--max-gap", type=_number(False), default=60.0, metavar="S",
                    help="a gap of more than S s of bag time between two messages is skipped, with a line "
                         "saying so (default 60; 0: wait for every gap)")
    sp.add_argument("--foxglove", nargs="?", type=port_number, const=8765, default=None, metavar="PORT",
                    help="serve the played topics to Foxglove on ws://127.0.0.1:PORT (default 8765); the first "
                         "message waits for the bridge's subscriptions")
    sp.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                    help="everything after it goes to ROS (remapping, namespace, log level)")


def run(args) -> int:
    from ..ros import replay_node as rn  # rclpy only for this command

    try:
        # the bag and the options first: a bad one is a line, before any ROS start-up
        rn.plan(args.bag, args.topics, args.start_offset, args.rate, args.clock)
    except rn.ReplayError as e:
        raise CommandError(f"replay: {e}") from None
    import rclpy

    ros_args = ["strainbeam", "--ros-args", *args.ros_args] if args.ros_args else ["strainbeam"]
    bridge = None
    wait_for = int(args.wait_for_subscribers)
    if args.foxglove is not None:
        bridge = _foxglove_bridge(args.foxglove)
        wait_for = max(wait_for, 1)  # the bridge subscribes to every played topic before the first message
    rclpy.init(args=ros_args)
    try:
        try:
            node = rn.PlayerNode(bag=str(args.bag), rate=float(args.rate), loop=bool(args.loop),
                                 start_offset=float(args.start_offset), topics=list(args.topics) or [""],
                                 clock=float(args.clock), start_paused=bool(args.start_paused),
                                 delay=float(args.delay), wait_for_subscribers=wait_for,
                                 max_gap=float(args.max_gap))
        except rn.ReplayError as e:  # a --ros-args -p override can still be bad
            raise CommandError(f"replay: {e}") from None
        print(rn.describe(node.plan, node.timeline.rate, node.loop), flush=True)
        try:
            return rn.spin(node)
        finally:
            node.destroy_node()
    finally:
        if rclpy.ok():
            rclpy.shutdown()
        if bridge is not None:
            import signal
            import subprocess

            bridge.send_signal(signal.SIGINT)
            try:
                bridge.wait(timeout=10)
            except subprocess.TimeoutExpired:
                bridge.kill()
