"""Foxglove bridge: the run's topics, live, in Foxglove (foxglove-sdk WebSocket server on loopback).

    python -m strainbeam_ros.ros.foxglove_bridge --ros-args -p port:=8765
    strainbeam launch hale_wing_aero --foxglove        # the launcher starts it beside the nodes
    strainbeam replay runs/lco --foxglove              # a recorded run, as it is replayed

Every topic on the graph (or `topics`) is advertised with its ros2msg schema (the text rosbag2 writes,
io/bag/types.py) and `cdr` encoding, and every message is forwarded as the bytes DDS delivered: what
Foxglove decodes is what a bag of the same run holds.  Log times follow the run's sim time (the
message's own stamp, as the recorder logs it), and the server broadcasts /clock as its time, so
Foxglove's timeline is the simulation's.  Clients connect with the WebSocket subprotocol
`foxglove.sdk.v1` to ws://127.0.0.1:PORT (Foxglove: "Open connection" -> "Foxglove WebSocket").
The server listens on 127.0.0.1 unless `host` says otherwise (the user's explicit choice).

foxglove-sdk 0.30.3 queues a channel's advertisement to a client before it records the channel as
advertised to that client: a subscription that arrives in between is refused (the client gets the error
status "Unknown channel ID: N", the bridge prints "... attempted to subscribe to unknown channel: N").
Rare, likelier on a loaded machine; the channel is there, so a client that subscribes again (or
reconnects) gets the topic.
"""
from __future__ import annotations

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..io.bag import leading_stamp_ns, stamp_offset
from ..io.bag.types import UnknownTypeError, schema_text
from . import messages, stopping
from .recorder_node import adapted_qos

PARAMETERS = {
    "host": "127.0.0.1",
    "port": 8765,  # 0: any free port (printed)
    "topics": [""],  # empty: every topic of the graph (in a namespace: the run's own)
    "exclude": ["/rosout", "/parameter_events"],
    "queue_depth": 100,
    "scan_period": 0.5,  # s of wall time between looks for new topics
}
CLOCK_TOPIC = "/clock"


def _Listener():
    """Says on stdout when a client's subscription to a topic is in effect (the server forwards that topic
    to it from then on): a user sees the client connect, a test knows when to start stepping."""
    import foxglove

    class Listener(foxglove.ServerListener):
        def on_subscribe(self, client, channel) -> None:
            print(f"strainbeam foxglove_bridge: client {client.id} subscribed to {channel.topic}", flush=True)

        def on_unsubscribe(self, client, channel) -> None:
            print(f"strainbeam foxglove_bridge: client {client.id} unsubscribed from {channel.topic}", flush=True)

    return Listener()


class FoxgloveBridge(Node):
    def __init__(self):
        super().__init__("strainbeam_foxglove")
        import foxglove

        for name, default in PARAMETERS.items():
            self.declare_parameter(name, default)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        self._fox = foxglove
        self.server = foxglove.start_server(name="strainbeam_ros", host=p["host"], port=int(p["port"]),
                                            capabilities=[foxglove.Capability.Time],
                                            server_listener=_Listener())
        self.wanted = {self.resolve_topic_name(t) for t in p["topics"] if t}
        self.exclude = {self.resolve_topic_name(t) for t in p["exclude"] if t}
        ns = self.get_namespace()
        self.scope = "" if ns == "/" else ns + "/"
        self.clock_topic = self.resolve_topic_name(CLOCK_TOPIC)
        self.channels: dict = {}  # topic -> foxglove.Channel
        self.subs: dict = {}
        self.skipped: set = set()
        self.forwarded = 0
        self.clock_ns = 0
        self.get_logger().info(f"Foxglove WebSocket server on ws://{p['host']}:{self.server.port} "
                               f"(subprotocol foxglove.sdk.v1)")
        print(f"strainbeam foxglove_bridge: ws://{p['host']}:{self.server.port}", flush=True)
        self.scan()
        self.create_timer(float(p["scan_period"]), self.scan)

    def scan(self) -> None:
        """Advertise and subscribe to the topics that appeared since the last look."""
        for topic, type_names in self.get_topic_names_and_types():
            if topic in self.subs or topic in self.skipped or topic in self.exclude:
                continue
            if self.wanted and topic not in self.wanted:
                continue
            if not self.wanted and self.scope and not topic.startswith(self.scope) and topic != self.clock_topic:
                continue
            if len(type_names) != 1:
                self.skipped.add(topic)
                continue
            offered = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue  # subscribers only so far: the publisher's QoS decides ours
            type_name = type_names[0]
            try:
                cls = messages.message_class(type_name)
                schema = schema_text(type_name).encode()
                offset = stamp_offset(type_name)
            except (UnknownTypeError, ValueError, ImportError, AttributeError) as e:
                self.get_logger().warn(f"not forwarding {topic}: type {type_name} is not available here ({e})")
                self.skipped.add(topic)
                continue
            self.channels[topic] = self._fox.Channel(
                topic, message_encoding="cdr", schema=self._fox.Schema(name=type_name, encoding="ros2msg", data=schema))
            self.subs[topic] = self.create_subscription(
                cls, topic, self._forwarder(topic, offset), adapted_qos(offered, int(self.params["queue_depth"])),
                raw=True)

    def _forwarder(self, topic: str, offset: int | None):
        channel = self.channels[topic]
        is_clock = topic == self.clock_topic

        def forward(data: bytes) -> None:
            t = leading_stamp_ns(data, offset) if offset is not None else None
            if is_clock and t is not None:
                self.clock_ns = t
                self.server.broadcast_time(t)
            channel.log(bytes(data), log_time=self.clock_ns if t is None else t)
            self.forwarded += 1

        return forward

    def close(self) -> None:
        for c in self.channels.values():
            c.close()
        self.server.stop()


def main(args=None) -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stopping.install()
    node = None
    try:
        node = FoxgloveBridge()
        rclpy.spin(node)
        return 0
    except stopping.StopRequested as e:
        return e.code
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        return 0
    except OSError as e:  # the port is taken, or the host cannot be bound
        print(f"strainbeam foxglove_bridge: error: cannot serve: {e}", flush=True)
        return 2
    finally:
        stopping.ignore()
        if node is not None:
            node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    import sys

    sys.exit(main())
