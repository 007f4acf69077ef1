"""The recorder node splits its bag as `ros2 bag record --max-bag-duration` does (over real DDS)."""
import signal
import sys
import time
from pathlib import Path

import yaml

from ros_required import require_ros

rclpy = require_ros()
import rclpy.executors  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ros"))
from graph_helpers import domain as graph_domain, spawn  # noqa: E402

from strainbeam_ros.io.bag import read_messages  # noqa: E402

MS = 1_000_000
N = 50  # /clock every 10 ms of sim time: 0 .. 0.49 s


def test_the_recorder_splits_by_duration_and_every_file_reads_back(tmp_path):
    domain = graph_domain()
    out = tmp_path / "run"
    rec = spawn(domain, "recorder_node", f"output:={out}", "topics:=[/clock]", "max_bag_duration:=0.1",
                "discovery_period:=0.05")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("clock_source", context=ctx)
        pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 60
        # two subscriptions of the recorder: its sim-time tracker at once, the recording one once it sees us
        while pub.get_subscription_count() < 2:
            assert rec.poll() is None and time.monotonic() < deadline, "the recorder never subscribed"
            ex.spin_once(timeout_sec=0.05)
        for k in range(N):
            c = Clock()
            c.clock.nanosec = k * 10 * MS
            pub.publish(c)
        # files start at 0, 0.11, 0.22, 0.33, 0.44 s (a message more than 0.1 s after its file's first)
        while not (out / "run_4.mcap").exists():
            assert rec.poll() is None and time.monotonic() < deadline, "the fifth file never appeared"
            ex.spin_once(timeout_sec=0.05)
        rec.send_signal(signal.SIGINT)  # takes what is still queued, then finalizes
        text = rec.communicate(timeout=30)[0]
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
        rclpy.shutdown(context=ctx)
    assert rec.returncode == 0, text
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == [f"run_{i}.mcap" for i in range(5)]
    assert [f["starting_time"]["nanoseconds_since_epoch"] for f in meta["files"]] == [i * 110 * MS for i in range(5)]
    assert [m.log_time_ns for m in read_messages(out)] == [k * 10 * MS for k in range(N)]
