"""Foxglove live: every topic advertised with its ros2msg schema, the messages byte-identical to a bag."""
import asyncio
import json
import re
import struct
import subprocess
import sys

import pytest

from ros_required import require_ros  # noqa: E402

require_ros()

import rclpy  # noqa: E402
from strainbeam_msgs.srv import StepN  # noqa: E402

from graph_helpers import domain, env, spawn  # noqa: E402
from strainbeam_ros.io.bag import read_messages  # noqa: E402
from strainbeam_ros.io.bag.types import schema_text  # noqa: E402

pytest.importorskip("foxglove")
from tornado.websocket import websocket_connect  # noqa: E402

STEPS = 5
CASE = ["structure.elements=4"]
DT = 1e-3  # cantilever_1m's


def _port(proc, seen, timeout=120.0):
    """The port the bridge announces (its log line and its stdout line both say ws://HOST:PORT); every line
    it prints goes to `seen`."""
    import queue
    import threading

    lines = queue.Queue()

    def read():
        for x in proc.stdout:
            lines.put(x)
            seen.append(x)

    threading.Thread(target=read, daemon=True).start()
    while True:
        try:
            line = lines.get(timeout=timeout)
        except queue.Empty:
            raise AssertionError(f"the bridge never said its port: {''.join(seen)}") from None
        m = re.search(r"ws://([0-9.]+):([0-9]+)", line)
        if m:
            assert m.group(1) == "127.0.0.1", line  # loopback by default
            return int(m.group(2))


async def _client(port, want_topics, step, printed, last_step=STEPS):
    """Connect, wait for the advertisements of want_topics, subscribe to them, then step() and collect
    the forwarded messages until every topic has the last step's (the initial state's too, if it left
    after the subscription)."""
    ws = await websocket_connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"])
    assert ws.selected_subprotocol == "foxglove.sdk.v1"
    inbox = asyncio.Queue()

    async def read():  # one reader for the connection: a message is never lost to a cancelled read
        while True:
            msg = await ws.read_message()
            inbox.put_nowait(msg)
            if msg is None:
                return

    reader = asyncio.create_task(read())
    channels, got, subs, topic_of, refused = {}, {}, [], {}, []

    async def take(timeout=120.0):
        """The next message from the server (None: none came within `timeout`), handled: advertisements
        kept, message data collected, a refused subscription sent again."""
        try:
            msg = await asyncio.wait_for(inbox.get(), timeout)
        except asyncio.TimeoutError:
            return None
        assert msg is not None, "server closed"
        if isinstance(msg, str):
            m = json.loads(msg)
            if m["op"] == "advertise":
                channels.update({c["id"]: c for c in m["channels"]})
            elif m["op"] == "status" and m["level"] == 2:  # an error
                # foxglove-sdk 0.30.3 sends a channel's advertisement before it records the channel as
                # advertised to this client: a subscription that arrives in between is refused as unknown
                # (seen on a loaded machine). The channel exists; subscribing again is the remedy.
                cid = re.fullmatch(r"Unknown channel ID: ([0-9]+)", m["message"])
                again = [s for s in subs if cid and s["channelId"] == int(cid.group(1))]
                assert again, m["message"]  # any other error is the bridge's or the test's
                refused.append(m["message"])
                await ws.write_message(json.dumps({"op": "subscribe", "subscriptions": again}))
        elif msg[0] == 1:  # message data: op, subscription, log time, payload
            sub, log_time = struct.unpack_from("<IQ", msg, 1)
            got.setdefault(topic_of[sub], []).append((log_time, msg[13:]))
        return msg

    try:
        while not set(want_topics) <= {c["topic"] for c in channels.values()}:
            assert await take() is not None, f"not advertised within 120 s: {want_topics}, {channels}"
        subs += [{"id": i, "channelId": cid} for i, (cid, c) in enumerate(channels.items())
                 if c["topic"] in want_topics]
        topic_of.update({s["id"]: channels[s["channelId"]]["topic"] for s in subs})
        await ws.write_message(json.dumps({"op": "subscribe", "subscriptions": subs}))
        # the server forwards a topic once it has taken the subscription: the bridge says so (the lines
        # come from a reader thread; between two looks, whatever the server sends is handled)
        while not all(any(f"subscribed to {t}\n" in line for line in printed) for t in want_topics):
            await take(timeout=0.05)
        await asyncio.get_running_loop().run_in_executor(None, step)
        last = round(last_step * DT * 1e9)
        while not all(got.get(t) and got[t][-1][0] == last for t in want_topics):
            assert await take() is not None, f"nothing forwarded within 120 s; so far {got.keys()}, {refused}"
    finally:
        ws.close()
        reader.cancel()
    return channels, got


def test_the_bridge_advertises_every_topic_and_forwards_the_bags_bytes(tmp_path):
    dom = domain()
    solver = spawn(dom, "solver_node", "case:=cantilever_1m", "pace:=lockstep", "duration:=0.02",
                   f"overrides:={CASE}", "wait_for_all_topics:=true")
    bridge = spawn(dom, "foxglove_bridge", "port:=0", "scan_period:=0.2")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom)
    try:
        printed = []
        port = _port(bridge, printed)
        node = rclpy.create_node("fox_probe", context=ctx)
        cli = node.create_client(StepN, "strainbeam_solver/step_n")
        if not cli.wait_for_service(timeout_sec=120):
            solver.send_signal(2)
            raise AssertionError(f"no solver service: {solver.communicate(timeout=30)[0]}")
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)

        def step():
            fut = cli.call_async(StepN.Request(steps=STEPS))
            ex.spin_until_future_complete(fut, timeout_sec=120)
            assert fut.result() is not None and fut.result().success, fut.result()

        want = ["/beam/poses", "/beam/state", "/tf", "/clock", "/body/odom"]
        channels, got = asyncio.run(asyncio.wait_for(_client(port, want, step, printed), 300))
    finally:
        for p in (solver, bridge):
            if p.poll() is None:
                p.send_signal(2)
        outs = [solver.communicate(timeout=60)[0], ""]
        bridge.wait(timeout=60)  # its output went to _port's reader
        rclpy.shutdown(context=ctx)
    assert bridge.returncode in (0, 130) and "Traceback" not in "".join(printed), printed
    by_topic = {c["topic"]: c for c in channels.values()}
    for topic in want:
        c = by_topic[topic]
        assert c["encoding"] == "cdr" and c["schemaEncoding"] == "ros2msg", c
        assert c["schema"] == schema_text(c["schemaName"]), topic  # rosbag2's schema text, the type's own
    assert by_topic["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage"
    # the same run, offline: its bag holds the bytes a recording of this graph holds
    out = tmp_path / "offline"
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "simulate", "cantilever_1m", "--duration", "0.02",
                        "--set", *CASE, "--out", str(out)], env=env(dom), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    bag = {}
    for m in read_messages(out / "bag"):
        bag.setdefault(m.topic, {})[m.log_time_ns] = m.data
    steps = [round(k * DT * 1e9) for k in range(STEPS + 1)]
    for topic in want:
        times = [t for t, _ in got[topic]]
        assert times == steps[-len(times):] and len(times) >= STEPS, (topic, times)  # every step, in order
        for t, payload in got[topic]:
            assert payload == bag[topic][t], (topic, t)


def test_replay_with_foxglove_serves_the_bags_bytes(tmp_path):
    """`strainbeam replay BAG --foxglove 0 --start-paused`: resumed once a client has subscribed, the
    client gets every message of the played topics, byte for byte the bag's."""
    from std_srvs.srv import Trigger

    dom = domain()
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "strainbeam_ros.cli", "simulate", "cantilever_1m", "--duration", "0.01",
                        "--set", *CASE, "--out", str(out)], env=env(dom), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    player = subprocess.Popen([sys.executable, "-m", "strainbeam_ros.cli", "replay", str(out / "bag"), "--foxglove", "0",
                               "--start-paused", "--topics", "/beam/poses", "/tf"], env=env(dom),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=dom)
    try:
        printed = []
        port = _port(player, printed)
        node = rclpy.create_node("fox_replay_probe", context=ctx)
        resume = node.create_client(Trigger, "/strainbeam_player/resume")
        assert resume.wait_for_service(timeout_sec=120)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)

        def go():
            fut = resume.call_async(Trigger.Request())
            ex.spin_until_future_complete(fut, timeout_sec=60)
            assert fut.result() is not None and fut.result().success

        channels, got = asyncio.run(asyncio.wait_for(_client(port, ["/beam/poses", "/tf"], go, printed, last_step=10),
                                                     300))
        assert player.wait(timeout=120) == 0, "".join(printed)
    finally:
        if player.poll() is None:
            player.send_signal(2)
            player.wait(timeout=60)
        rclpy.shutdown(context=ctx)
    bag = {}
    for m in read_messages(out / "bag"):
        bag.setdefault(m.topic, []).append(m.data)
    for topic in ("/beam/poses", "/tf"):
        assert [p for _, p in got[topic]] == bag[topic], topic  # every message, in order, byte for byte
