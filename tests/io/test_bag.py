"""Bags written by io/bag read back intact through mcap + mcap_ros2, rclpy and rosbags (no one here wrote
those); truncated files are reported and repaired; write failures are loud."""
import errno
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_required import require_ros  # noqa: E402

rclpy = require_ros()
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from strainbeam_ros import cli  # noqa: E402
from strainbeam_ros.io import bag  # noqa: E402
from strainbeam_ros.io.bag import types  # noqa: E402
from strainbeam_ros.ros import messages  # noqa: E402

STEP_NS = 1_000_000
N_NODES = 11


def _step_messages(k: int):
    """One solver step's messages, built by the project's own converters: (topic, type, msg)."""
    t = k * STEP_NS / 1e9
    rng = np.random.default_rng(k)
    pos = rng.normal(size=(N_NODES, 3))
    rot = np.tile(np.eye(3), (N_NODES, 1, 1))
    n_eps = 4 * (N_NODES - 1)
    state = messages.beam_state(t, k, rng.normal(size=n_eps), rng.normal(size=n_eps), rng.normal(size=3),
                                rng.normal(size=3), True, pos, rot, rng.normal(size=(N_NODES, 3)),
                                rng.normal(size=(N_NODES, 3)), ["wing"], [N_NODES], 3, 1e-9, "world")
    arr, each = messages.strain_gauges(t, ["root", "mid"], [1e-4 * k, np.nan], [1e-4 * k, 2e-4], [True, False],
                                       "body")
    out = [("beam/poses", "geometry_msgs/msg/PoseArray", messages.pose_array(t, pos, rot, "world")),
           ("beam/state", "strainbeam_msgs/msg/BeamState", state),
           ("strain_gauges", "strainbeam_msgs/msg/StrainGaugeArray", arr),
           ("strain_gauges/root", "strainbeam_msgs/msg/StrainGauge", each[0]),
           ("body/odom", "nav_msgs/msg/Odometry",
            messages.odometry(t, pos[0], np.eye(3), rng.normal(size=3), rng.normal(size=3), "world", "body"))]
    if k % 10 == 0:
        out.append(("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray",
                    messages.diagnostics(t, "strainbeam_solver", {"step": k, "sim_time_s": f"{t:.6f}"})))
    out.append(("/clock", "rosgraph_msgs/msg/Clock", messages.clock(t)))
    return out


def _write(path, steps, **kw):
    """Record `steps` steps; returns [(topic, type, log_ns, bytes, msg)] in write order."""
    written = []
    with bag.BagWriter(path, **kw) as b:
        for k in range(steps):
            for topic, type_name, msg in _step_messages(k):
                b.add_topic(topic, type_name)
                data = serialize_message(msg)
                b.write(topic, k * STEP_NS, data, publish_time_ns=k * STEP_NS + 7)
                written.append((bag.writer.absolute_topic(topic), type_name, k * STEP_NS, data, msg))
    return written


def _plain(x, like):
    """A message as nested plain values, with the field names of the rclpy message `like` (each reader
    has its own classes: rclpy, mcap_ros2 dynamic, rosbags dataclasses)."""
    if hasattr(like, "get_fields_and_field_types"):
        return {f: _plain(getattr(x, f), getattr(like, f)) for f in like.get_fields_and_field_types()}
    if isinstance(like, (list, tuple, np.ndarray)) or type(like).__name__ == "array":
        return [_plain(a, b) for a, b in zip(list(x), list(like), strict=True)]
    if isinstance(x, (bytes, bytearray)) and len(x) == 1:
        return x[0]
    if isinstance(x, float) or isinstance(x, np.floating):
        return "nan" if np.isnan(x) else float(x)
    if isinstance(x, (np.integer, np.bool_)):
        return x.item()
    return x


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "run1"
    return path, _write(path, 60, chunk_size=16 * 1024)


def test_mcap_ros2_decodes_every_message_type_and_time(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, written = recorded
    with open(path / "run1_0.mcap", "rb") as f:
        got = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(log_time_order=False))
    assert len(got) == len(written)
    for (schema, channel, message, decoded), (topic, type_name, t, data, msg) in zip(got, written):
        assert (channel.topic, schema.name, message.log_time, message.publish_time) == (topic, type_name, t, t + 7)
        assert message.data == data
        assert _plain(decoded, msg) == _plain(msg, msg)


def test_rclpy_deserializes_every_message(recorded):
    path, written = recorded
    got = list(bag.read_messages(path))
    # the reader orders by log time; within one step the file order is kept
    assert [(m.topic, m.log_time_ns) for m in got] == [(w[0], w[2]) for w in written]
    for m, (topic, type_name, t, data, msg) in zip(got, written):
        assert (m.type_name, m.publish_time_ns, m.data) == (type_name, t + 7, data)
        back = deserialize_message(m.data, type(msg))
        assert _plain(back, msg) == _plain(msg, msg)  # (== on messages fails on the NaN gauge)


def _rosbags_typestore():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    share = types.share_dirs()[0] / "strainbeam_msgs" / "msg"
    custom = {}
    for f in sorted(share.glob("*.msg")):
        custom.update(get_types_from_msg(f.read_text(), f"strainbeam_msgs/msg/{f.stem}"))
    store.register(custom)
    return store


def test_rosbags_reads_the_folder_with_the_custom_types_registered(recorded):
    from rosbags.rosbag2 import Reader

    path, written = recorded
    store = _rosbags_typestore()
    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        expected = {}
        for topic, type_name, *_ in written:
            expected[topic] = expected.get(topic, 0) + 1
        assert {t: c.msgcount for t, c in conns.items()} == expected
        for topic, type_name, *_ in written:
            c = conns[topic]
            assert (c.msgtype, c.digest) == (type_name, types.type_hash(type_name))
            assert c.digest.startswith("RIHS01_")
            assert c.ext.offered_qos_profiles[0].reliability.name == "RELIABLE"
        got = list(reader.messages())
    assert len(got) == len(written)
    by_key = {}
    for conn, t, raw in got:
        by_key.setdefault((conn.topic, t), []).append(bytes(raw))
    for topic, type_name, t, data, msg in written:
        raw = by_key[(topic, t)].pop(0)
        assert raw == data
        assert _plain(store.deserialize_cdr(raw, type_name), msg) == _plain(msg, msg)


def test_schemas_channels_and_metadata_as_rosbag2_writes_them(recorded):
    from mcap.reader import make_reader

    path, written = recorded
    with open(path / "run1_0.mcap", "rb") as f:
        r = make_reader(f)
        assert r.get_header().profile == "ros2"
        summary = r.get_summary()
        meta = [m for m in r.iter_metadata() if m.name == "rosbag2"]
    schemas = {s.name: s for s in summary.schemas.values()}
    pa = schemas["geometry_msgs/msg/PoseArray"]
    text = pa.data.decode()
    assert pa.encoding == "ros2msg"
    assert text.startswith(types.msg_text("geometry_msgs/msg/PoseArray"))
    for dep in ("geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion", "std_msgs/Header",
                "builtin_interfaces/Time"):
        assert text.count(f"{'=' * 80}\nMSG: {dep}\n") == 1, dep
    assert "MSG: strainbeam_msgs/StrainGauge\n" in schemas["strainbeam_msgs/msg/StrainGaugeArray"].data.decode()
    for ch in summary.channels.values():
        assert ch.message_encoding == "cdr"
        assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        (q,) = yaml.safe_load(ch.metadata["offered_qos_profiles"])
        assert q["reliability"] == "reliable" and q["durability"] == "volatile"
        assert q["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert summary.statistics.message_count == len(written)
    assert len(summary.chunk_indexes) > 3  # 16 KiB chunks
    (record,) = meta
    info = yaml.safe_load(record.metadata["serialized_metadata"])
    on_disk = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info == on_disk
    assert (info["version"], info["storage_identifier"], info["ros_distro"]) == (9, "mcap", "jazzy")
    assert info["message_count"] == len(written)
    assert info["duration"]["nanoseconds"] == 59 * STEP_NS
    assert info["relative_file_paths"] == ["run1_0.mcap"]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/beam/poses"]["message_count"] == 60
    assert topics["/diagnostics"]["message_count"] == 6
    assert topics["/beam/poses"]["topic_metadata"]["offered_qos_profiles"][0]["history"] == "unknown"


def test_the_log_time_window_is_half_open(recorded):
    path, written = recorded
    got = list(bag.read_messages(path, topics=["/clock"], start_ns=10 * STEP_NS, end_ns=20 * STEP_NS))
    assert [m.log_time_ns for m in got] == [k * STEP_NS for k in range(10, 20)]


def _chunk_offsets(file):
    """(start, length, messages in it) of each chunk, from the file's chunk indexes."""
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    data = file.read_bytes()
    with open(file, "rb") as f:
        idx = make_reader(f).get_summary().chunk_indexes
    out = []
    for c in idx:
        body = data[c.chunk_start_offset + 9:c.chunk_start_offset + c.chunk_length]  # after opcode, length
        recs = breakup_chunk(Chunk.read(ReadDataStream(io.BytesIO(body))))
        out.append((c.chunk_start_offset, c.chunk_length, sum(isinstance(r, Message) for r in recs)))
    return out


def _cut(src: Path, dst: Path, size: int) -> Path:
    dst.mkdir()
    (dst / f"{dst.name}_0.mcap").write_bytes(src.read_bytes()[:size])
    return dst


def test_a_bag_cut_mid_chunk_is_reported_and_what_precedes_the_cut_is_read_and_repaired(recorded, tmp_path):
    from rosbags.rosbag2 import Reader

    path, written = recorded
    file = path / "run1_0.mcap"
    chunks = _chunk_offsets(file)
    start, length, _ = chunks[3]
    cut = _cut(file, tmp_path / "cut", start + length // 2)
    before = written[:sum(c[2] for c in chunks[:3])]  # messages of the three complete chunks

    info = bag.bag_info(cut)
    assert not info.finalized
    assert info.readable_bytes == start
    assert f"chunk record at byte {start} is cut" in info.stop_reason
    assert info.message_count == len(before) and info.chunk_count == 3
    assert info.end_ns == before[-1][2]
    assert [m.data for m in bag.read_messages(cut)] == [w[3] for w in before]

    fixed = bag.repair(cut, tmp_path / "fixed")
    assert fixed.finalized and fixed.message_count == len(before)
    assert not (cut / "metadata.yaml").exists()  # the input is left as it was
    with Reader(tmp_path / "fixed") as reader:  # an independent reader accepts the repaired bag
        assert [bytes(raw) for _, _, raw in reader.messages()] == [w[3] for w in before]
    got = list(bag.read_messages(tmp_path / "fixed"))
    assert [(m.topic, m.type_name, m.log_time_ns, m.publish_time_ns) for m in got] == \
        [(w[0], w[1], w[2], w[2] + 7) for w in before]
    # the offered QoS and type hashes survive the repair
    assert {t.topic: t.type_hash for t in fixed.topics} == {t.topic: t.type_hash for t in bag.bag_info(path).topics}


@pytest.mark.parametrize("where", ["header", "first_chunk", "summary"])
def test_cuts_anywhere_leave_a_readable_prefix(recorded, tmp_path, where):
    path, written = recorded
    file = path / "run1_0.mcap"
    chunks = _chunk_offsets(file)
    size = {"header": 20, "first_chunk": chunks[0][0] + 100, "summary": file.stat().st_size - 50}[where]
    info = bag.bag_info(_cut(file, tmp_path / "cut", size))
    assert not info.finalized and info.stop_reason
    n = {"header": 0, "first_chunk": 0, "summary": len(written)}[where]
    assert info.message_count == n
    assert bag.repair(tmp_path / "cut", tmp_path / "fixed").message_count == n


def test_cli_info_and_repair(recorded, tmp_path, capsys):
    path, written = recorded
    file = path / "run1_0.mcap"
    start, length, _ = _chunk_offsets(file)[1]
    cut = _cut(file, tmp_path / "cut", start + 10)
    assert cli.main(["bag", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Finalized:     yes" in out
    assert re.search(r"/beam/state +strainbeam_msgs/msg/BeamState +count 60 +qos reliable/volatile", out)
    assert cli.main(["bag", "info", str(cut), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["finalized"] is False and d["readable_bytes"] == start
    assert cli.main(["bag", "repair", str(cut)]) == 0
    out = capsys.readouterr().out
    assert f"the source stops at byte {start}" in out
    assert bag.bag_info(tmp_path / "cut_repaired").finalized
    # a second repair into the same folder, a missing bag: one line, exit 2
    assert cli.main(["bag", "repair", str(cut)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists and is not empty" in err
    assert cli.main(["bag", "info", str(tmp_path / "nothing")]) == 2
    assert "no bag at" in capsys.readouterr().err


def test_chunks_span_less_than_max_chunk_duration(tmp_path):
    written = _write(tmp_path / "b", 100, chunk_size=1 << 30, max_chunk_duration_ns=10 * STEP_NS)
    from mcap.reader import make_reader

    with open(tmp_path / "b" / "b_0.mcap", "rb") as f:
        idx = make_reader(f).get_summary().chunk_indexes
    assert len(idx) == 10
    assert all(c.message_end_time - c.message_start_time < 10 * STEP_NS for c in idx)
    assert len(list(bag.read_messages(tmp_path / "b"))) == len(written)


def test_an_existing_bag_or_a_file_in_the_way_is_refused(recorded, tmp_path):
    path, _ = recorded
    with pytest.raises(bag.BagWriteError, match="exists and is not empty"):
        bag.BagWriter(path)
    (tmp_path / "file").write_text("x")
    with pytest.raises(bag.BagWriteError, match="cannot create bag folder .*file/b"):
        bag.BagWriter(tmp_path / "file" / "b")


def _in_child(fn, uid=None) -> str:
    """Run fn() in a forked child (optionally as another user) and return what it returns (a str)."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: no exec, the interpreter is already loaded
        try:
            os.close(r)
            if uid is not None:
                os.setgid(uid)
                os.setuid(uid)
            out = fn()
        except BaseException as e:  # noqa: BLE001 - reported to the parent
            out = f"child failed: {type(e).__name__}: {e}"
        os.write(w, out.encode())
        os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        out = f.read().decode()
    os.waitpid(pid, 0)
    return out


def test_an_unwritable_folder_is_a_clear_error():
    with tempfile.TemporaryDirectory() as top:
        os.chmod(top, 0o755)
        parent = Path(top) / "ro"
        parent.mkdir()
        parent.chmod(0o555)

        def attempt():
            try:
                bag.BagWriter(parent / "bag")
            except bag.BagWriteError as e:
                return str(e)
            return "no error"

        # root writes anywhere: try it as an unprivileged user, the case a user meets
        out = _in_child(attempt, uid=65534 if os.geteuid() == 0 else None)
        assert out == f"cannot create bag folder {parent / 'bag'}: Permission denied"
        assert not (parent / "bag").exists()


def test_disk_full_raises_and_what_was_written_is_recoverable(tmp_path, monkeypatch):
    calls = {"n": 0}
    real = os.write

    def full(fd, data):
        calls["n"] += 1
        if calls["n"] > 6:  # header, then a few chunks
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data)

    monkeypatch.setattr(bag.writer.os, "write", full)
    b = bag.BagWriter(tmp_path / "b", chunk_size=4096)
    b.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    with pytest.raises(bag.BagWriteError, match=r"cannot write bag file .*b_0.mcap: disk full"):
        for k in range(10_000):
            b.write("/clock", k * STEP_NS, serialize_message(messages.clock(k * 1e-3)))
    with pytest.raises(bag.BagWriteError, match="stopped at an earlier write error"):
        b.write("/clock", 0, serialize_message(messages.clock(0.0)))
    b.close()
    monkeypatch.setattr(bag.writer.os, "write", real)
    info = bag.bag_info(tmp_path / "b")
    assert not info.finalized and info.message_count > 0
    assert [m.log_time_ns for m in bag.read_messages(tmp_path / "b")] == \
        [k * STEP_NS for k in range(info.message_count)]


def test_a_real_write_limit_from_the_kernel_stops_the_writer(tmp_path):
    # RLIMIT_FSIZE: the kernel refuses the write (EFBIG) the way a full disk refuses it (ENOSPC)
    code = textwrap.dedent(f"""
        import resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
        from strainbeam_ros.io.bag import BagWriter, BagWriteError
        b = BagWriter({str(tmp_path / 'b')!r}, chunk_size=2048, compression='none')
        b.add_topic('/data', 'std_msgs/msg/String')
        try:
            for k in range(100000):
                b.write('/data', k, b'\\x00\\x01\\x00\\x00' + bytes(200))
        except BagWriteError as e:
            print(e); sys.exit(3)
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 3, r.stderr
    assert "cannot write bag file" in r.stdout and "file too large" in r.stdout
    assert bag.bag_info(tmp_path / "b").message_count > 0


def test_after_sigkill_at_most_the_open_chunk_is_lost(tmp_path):
    """A writer killed mid-run loses only messages of its open chunk: < max_chunk_duration of log time."""
    bound_ns = 50 * STEP_NS
    code = textwrap.dedent(f"""
        import sys
        from rclpy.serialization import serialize_message
        from strainbeam_ros.ros import messages
        from strainbeam_ros.io.bag import BagWriter
        b = BagWriter({str(tmp_path / 'b')!r}, max_chunk_duration_ns={bound_ns})
        b.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        for k in range(10**9):
            b.write('/clock', k * {STEP_NS}, serialize_message(messages.clock(k * 1e-3)))
            print(k, flush=True)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    for line in p.stdout:
        if int(line) >= 400:
            break
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    # the last step the writer had returned from (a line cut by the kill reads as a smaller number)
    reported = max([int(line)] + [int(rest) for rest in p.stdout if rest.strip()])
    info = bag.repair(tmp_path / "b", tmp_path / "fixed")
    got = [m.log_time_ns for m in bag.read_messages(tmp_path / "fixed")]
    assert got == [k * STEP_NS for k in range(len(got))]  # a prefix, nothing reordered or torn
    # steps 0..reported were returned from; one more may have been written before its line was printed
    lost = reported + 1 - len(got)
    assert -1 <= lost and lost * STEP_NS < bound_ns, (reported, len(got))
    assert info.finalized


def test_the_leading_stamp_is_read_from_raw_cdr_in_either_byte_order():
    assert types.has_leading_stamp("geometry_msgs/msg/PoseArray")
    assert types.has_leading_stamp("rosgraph_msgs/msg/Clock")
    assert types.has_leading_stamp("geometry_msgs/msg/PoseStamped")  # through a nested Header
    assert types.has_leading_stamp("strainbeam_msgs/msg/BeamState")
    assert not types.has_leading_stamp("std_msgs/msg/Float64MultiArray")
    assert not types.has_leading_stamp("geometry_msgs/msg/Pose")
    t_ns = 12 * 1_000_000_000 + 345_678_901
    le = serialize_message(messages.pose_array(t_ns / 1e9, np.zeros((1, 3)), np.eye(3)[None], "world"))
    assert le[:2] == b"\x00\x01"
    assert types.leading_stamp_ns(le) == t_ns
    be = b"\x00\x00\x00\x00" + (12).to_bytes(4, "big") + (345_678_901).to_bytes(4, "big")
    assert types.leading_stamp_ns(be) == t_ns
    assert types.leading_stamp_ns(b"\x00\x01\x00\x00\x01") is None  # too short


@pytest.mark.parametrize("kw", [{"compression": "none"}, {"compression": "lz4"}, {"storage_preset": "zstd_small"},
                                {"storage_preset": "zstd_fast"}], ids=lambda kw: next(iter(kw.values())))
def test_every_compression_and_preset_reads_back_through_rosbags(tmp_path, kw):
    from rosbags.rosbag2 import Reader

    written = _write(tmp_path / "b", 5, chunk_size=8192, **kw)
    with Reader(tmp_path / "b") as reader:
        assert [bytes(raw) for _, _, raw in reader.messages()] == [w[3] for w in written]
    want = {"none": "", "lz4": "lz4"}.get(kw.get("compression"), "zstd")
    assert bag.bag_info(tmp_path / "b").compression == want


def test_the_bag_library_imports_no_ros():
    code = ("import sys, strainbeam_ros.io.bag\n"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'std_msgs')]\n"
            "print(bad); sys.exit(1 if bad else 0)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_a_tf_message_is_logged_at_its_first_transforms_stamp():
    """TFMessage has no header of its own: its stamp is the first transform's (after the sequence length);
    an empty one has none."""
    assert types.stamp_offset("tf2_msgs/msg/TFMessage") == 4
    assert types.stamp_offset("geometry_msgs/msg/PoseArray") == 0
    assert types.stamp_offset("std_msgs/msg/Float64MultiArray") is None
    t_ns = 7 * 1_000_000_000 + 10_000_000
    rows = np.array([[1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]])
    data = messages.tf_message_cdr(t_ns / 1e9, "world", ["body", "wing"], rows)
    from tf2_msgs.msg import TFMessage

    assert deserialize_message(data, TFMessage) == messages.tf_message(t_ns / 1e9, "world", ["body", "wing"], rows)
    assert types.leading_stamp_ns(data, 4) == t_ns
    assert types.leading_stamp_ns(data) != t_ns  # offset 0 reads the length and the first header's start
    empty = messages.tf_message_cdr(t_ns / 1e9, "world", [], np.zeros((0, 7)))
    assert types.leading_stamp_ns(empty, 4) is None
