"""Bags split over several files, as rosbag2 splits them (`--max-bag-size`, `--max-bag-duration`):
the writer's split rule and file naming, metadata.yaml listing every file, and every reader here
(`bag info`, read_messages, `view`'s loader, `replay`) reading all of them, in order; a listed file
that is missing is said clearly, not skipped silently.  rosbags (which reads rosbag2 split bags)
and mcap read the same files independently."""
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest
import yaml

from ros_required import require_ros

rclpy = require_ros()
from geometry_msgs.msg import Point, Pose, Quaternion  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import Header  # noqa: E402
from strainbeam_msgs.msg import BeamState  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ros"))
from graph_helpers import domain as graph_domain, env as graph_env  # noqa: E402

from strainbeam_ros import cli  # noqa: E402
from strainbeam_ros.io import beam_run  # noqa: E402
from strainbeam_ros.io.bag import (BagWriter, MissingBagFileWarning, bag_files, bag_info,  # noqa: E402
                                   read_messages)
from strainbeam_ros.ros import replay_node as rn  # noqa: E402

MS = 1_000_000
T0 = 1_797_437_327_112_411_371  # an epoch-like start: 19 digits, more than a float holds
STEPS = 300  # 3 s at 100 Hz
NODES = 5


def _beam(ns: int, k: int) -> bytes:
    msg = BeamState(header=Header(frame_id="world"), step=k, strain=[0.0] * 8, strain_rate=[0.0] * 8,
                    node_poses=[Pose(position=Point(x=0.0, y=-0.25 * i, z=1e-3 * k * i), orientation=Quaternion(w=1.0))
                                for i in range(NODES)],
                    member_names=["beam"], member_node_counts=[NODES])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return serialize_message(msg)


def write_split(path, **split):
    """STEPS steps of beam/state + /clock 10 ms apart, split as asked; returns [(topic, log ns, bytes)]."""
    written = []
    with BagWriter(path, chunk_size=16 << 10, **split) as bag:
        bag.add_topic("beam/state", "strainbeam_msgs/msg/BeamState")
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k in range(STEPS):
            ns = T0 + k * 10 * MS
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(ns, 1_000_000_000)
            for topic, data in (("/beam/state", _beam(ns, k)), ("/clock", serialize_message(c))):
                bag.write(topic, ns, data)
                written.append((topic, ns, data))
    return written


@pytest.fixture(scope="module")
def by_duration(tmp_path_factory):
    path = tmp_path_factory.mktemp("split") / "flight"
    return path, write_split(path, max_bagfile_duration_ns=250 * MS)


def _meta(path):
    return yaml.safe_load((Path(path) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def test_split_by_duration_follows_rosbag2s_rule_and_naming(by_duration):
    path, written = by_duration
    meta = _meta(path)
    n = len(meta["relative_file_paths"])
    # a new file when a message is more than 250 ms after the file's first: files start 260 ms apart
    assert n == 12
    assert meta["relative_file_paths"] == [f"flight_{i}.mcap" for i in range(n)]
    starts = [f["starting_time"]["nanoseconds_since_epoch"] for f in meta["files"]]
    assert starts == [T0 + i * 260 * MS for i in range(n)]
    assert all(f["duration"]["nanoseconds"] == 250 * MS for f in meta["files"][:-1])
    assert [f["message_count"] for f in meta["files"]] == [52] * (n - 1) + [len(written) - 52 * (n - 1)]
    assert meta["message_count"] == len(written)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == T0
    # every file is a complete MCAP file on its own (summary, schemas, channels) that says so
    from mcap.reader import make_reader

    for name, f in zip(meta["relative_file_paths"], meta["files"]):
        with open(path / name, "rb") as fh:
            s = make_reader(fh).get_summary()
        assert s.statistics.message_count == f["message_count"]
        assert {c.topic for c in s.channels.values()} == {"/beam/state", "/clock"}


def test_split_by_size_starts_a_file_once_the_current_one_reaches_the_limit(tmp_path):
    written = write_split(tmp_path / "b", max_bagfile_size=40_000, compression="none")
    meta = _meta(tmp_path / "b")
    files = [tmp_path / "b" / f for f in meta["relative_file_paths"]]
    assert len(files) >= 3
    assert sum(f["message_count"] for f in meta["files"]) == len(written)
    # every file but the last reached the limit before the next one was started (chunks of 16 KiB:
    # a file is at most one chunk and its summary past the limit)
    for f in files[:-1]:
        assert 40_000 <= f.stat().st_size < 40_000 + (16 << 10) + 8_000, f
    assert [m.data for m in read_messages(tmp_path / "b")] == [d for _, _, d in written]


def test_every_reader_reads_every_file_in_order(by_duration, tmp_path):
    path, written = by_duration
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing is missing: no warning
        got = [(m.topic, m.log_time_ns, m.data) for m in read_messages(path)]
    assert got == written  # all 600, in log-time order across the 12 files
    info = bag_info(path)
    assert info.message_count == len(written) and len(info.files) == 12 and info.finalized
    assert {t.topic: t.message_count for t in info.topics} == {"/beam/state": STEPS, "/clock": STEPS}
    assert (info.start_ns, info.end_ns) == (T0, T0 + (STEPS - 1) * 10 * MS)
    run = beam_run.load_run(path)  # what view and plot read
    assert len(run.t) == STEPS and run.positions[-1, -1, 2] == pytest.approx(1e-3 * (STEPS - 1) * (NODES - 1))
    pl = rn.plan(str(path))
    assert pl.messages == len(written) and pl.missing == []
    # independent readers of the same folder
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(path)]) as r:
        assert sum(1 for _ in r.messages()) == len(written)
    # a killed recorder leaves no metadata.yaml: the files are taken by their _N index (10, 11 after 9)
    copy = tmp_path / "flight"
    shutil.copytree(path, copy)
    (copy / "metadata.yaml").unlink()
    assert [f.name for f in bag_files(copy)[0]] == [f"flight_{i}.mcap" for i in range(12)]
    assert [(m.topic, m.log_time_ns, m.data) for m in read_messages(copy)] == written


def test_a_missing_file_is_said_and_the_rest_is_read(by_duration, tmp_path, capsys):
    path, written = by_duration
    copy = tmp_path / "flight"
    shutil.copytree(path, copy)
    (copy / "flight_3.mcap").unlink()
    with pytest.warns(MissingBagFileWarning, match="flight_3.mcap"):
        got = list(read_messages(copy))
    assert len(got) == len(written) - 52
    info = bag_info(copy)
    assert info.missing_files == ["flight_3.mcap"] and info.message_count == len(written) - 52
    assert cli.main(["bag", "info", str(copy)]) == 0
    out, err = capsys.readouterr()
    assert "Missing:       flight_3.mcap" in out and "Files:         11" in out
    assert "warning" in err and "flight_3.mcap" in err
    assert rn.plan(str(copy)).missing == ["flight_3.mcap"]
    assert "flight_3.mcap" in rn.describe(rn.plan(str(copy)), 1.0, False)
    assert cli.main(["view", str(copy), "--save", str(tmp_path / "v.rrd")]) == 0
    assert "flight_3.mcap" in capsys.readouterr().err


def test_repair_of_a_split_bag_keeps_every_file(by_duration, tmp_path):
    path, written = by_duration
    from strainbeam_ros.io.bag import repair

    out = repair(path, tmp_path / "one")
    assert out.message_count == len(written) and len(out.files) == 1
    assert [(m.topic, m.log_time_ns, m.data) for m in read_messages(tmp_path / "one")] == written


def test_replay_plays_every_file_of_a_split_bag(tmp_path):
    """Over real DDS: the player sends every message of every file, in order."""
    path = tmp_path / "flight"
    written = [w for w in write_split(path, max_bagfile_duration_ns=250 * MS) if w[0] == "/beam/state"]
    assert len(_meta(path)["relative_file_paths"]) == 12
    domain = graph_domain()
    proc = subprocess.Popen([sys.executable, "-m", "strainbeam_ros.cli", "replay", str(path), "--topics", "beam/state",
                             "--rate", "10", "--wait-for-subscribers", "1"], env=graph_env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    got = []
    try:
        node = rclpy.create_node("split_probe", context=ctx)
        node.create_subscription(BeamState, "/beam/state", lambda data: got.append(bytes(data)),
                                 QoSProfile(depth=1000), raw=True)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 2  # what is still in flight after the player's exit
        while len(got) < len(written) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
    finally:
        if proc.poll() is None:
            proc.kill()
        out = proc.communicate(timeout=30)[0]
        rclpy.shutdown(context=ctx)
    assert proc.returncode == 0, out
    assert got == [d + b"\0" * (-len(d) % 4) for _, _, d in written]
