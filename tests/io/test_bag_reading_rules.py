"""rosbag2's reading rules as a user meets them: times printed from integer nanoseconds (no float on
the way), topic names matched whether the bag stores them relative or absolute, and a sqlite3 bag
named as such instead of "not an MCAP file"."""
import json
import sqlite3

import pytest
import yaml

from ros_required import require_ros

require_ros()
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from strainbeam_ros import cli  # noqa: E402
from strainbeam_ros.commands.bag import seconds  # noqa: E402
from strainbeam_ros.io.bag import BagReadError, BagWriter, bag_info, types  # noqa: E402
from strainbeam_ros.ros import replay_node as rn  # noqa: E402

T0 = 1_797_437_327_112_411_371  # wall-clock-like log time: float seconds would print ...112411499
T1 = T0 + 2_000_000_007


def _clock(ns):
    c = Clock()
    c.clock.sec, c.clock.nanosec = divmod(ns, 1_000_000_000)
    return serialize_message(c)


def test_seconds_are_printed_from_integer_nanoseconds():
    assert f"{T0 / 1e9:.9f}" != "1797437327.112411371"  # what the float path printed
    assert seconds(T0) == "1797437327.112411371 s"
    assert seconds(5) == "0.000000005 s" and seconds(0) == "0.000000000 s" and seconds(None) == "-"
    assert seconds(-1_500_000_000) == "-1.500000000 s"


def test_bag_info_prints_the_bags_exact_nanoseconds(tmp_path, capsys):
    with BagWriter(tmp_path / "b") as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.write("/clock", T0, _clock(T0))
        bag.write("/clock", T1, _clock(T1))
    assert cli.main(["bag", "info", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "Start:         1797437327.112411371 s" in out
    assert "End:           1797437329.112411378 s" in out
    assert "Duration:      2.000000007 s" in out
    assert cli.main(["bag", "info", str(tmp_path / "b"), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert (d["start_ns"], d["end_ns"], d["duration_ns"]) == (T0, T1, 2_000_000_007)


def _foreign_bag(path):
    """A bag as another recorder writes it: MCAP with relative topic names (the mcap library's own
    writer, not ours, which always stores absolute names)."""
    from mcap.writer import Writer

    path.mkdir()
    with open(path / "foreign_0.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="another recorder")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", types.schema_text("std_msgs/msg/String").encode())
        ids = {t: w.register_channel(t, "cdr", sid) for t in ("AAA", "ns/BBB", "/CCC")}
        for k in range(3):
            for t, cid in ids.items():
                w.add_message(cid, log_time=k * 1000, publish_time=k * 1000,
                              data=serialize_message(String(data=f"{t} {k}")))
        w.finish()
    return path


@pytest.mark.parametrize("given, played", [(["AAA"], ["AAA"]), (["/AAA"], ["AAA"]), (["ns/BBB"], ["ns/BBB"]),
                                           (["/ns/BBB", "CCC"], ["ns/BBB", "/CCC"]), (["AAA", "/AAA"], ["AAA"])])
def test_replay_topics_match_relative_and_absolute_names_both_ways(tmp_path, given, played):
    bag = _foreign_bag(tmp_path / "foreign")
    pl = rn.plan(str(bag), given)
    assert list(pl.tracks) == played  # as the bag spells them (that is what read_messages filters on)
    assert pl.messages == 3 * len(played)


def test_an_unknown_topic_names_what_the_bag_has(tmp_path, capsys):
    bag = _foreign_bag(tmp_path / "foreign")
    with pytest.raises(rn.ReplayError, match=r"topic DDD not in bag .* \(it has /CCC, AAA, ns/BBB\)"):
        rn.plan(str(bag), ["DDD"])
    assert cli.main(["replay", str(bag), "--topics", "DDD"]) == 2
    assert "DDD not in bag" in capsys.readouterr().err


def _sqlite_bag(path):
    """What `ros2 bag record -s sqlite3` leaves: metadata.yaml (storage sqlite3) and a .db3 database."""
    path.mkdir()
    db = sqlite3.connect(path / "old_0.db3")
    db.execute("CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, "
               "serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL)")
    db.execute("CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, "
               "data BLOB NOT NULL)")
    db.commit()
    db.close()
    (path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": {
        "version": 5, "storage_identifier": "sqlite3", "relative_file_paths": ["old_0.db3"],
        "duration": {"nanoseconds": 0}, "starting_time": {"nanoseconds_since_epoch": 0}, "message_count": 0,
        "topics_with_message_count": [], "compression_format": "", "compression_mode": ""}}))
    return path


@pytest.mark.parametrize("form", ["folder", "folder without metadata", "the .db3 file", "renamed .mcap"])
def test_a_sqlite3_bag_is_named_as_such(tmp_path, capsys, form):
    bag = _sqlite_bag(tmp_path / "old")
    if form == "folder without metadata":
        (bag / "metadata.yaml").unlink()
    elif form == "the .db3 file":
        bag = bag / "old_0.db3"
    elif form == "renamed .mcap":  # the content decides, not the name
        (bag / "metadata.yaml").unlink()
        bag = (bag / "old_0.db3").rename(bag / "old_0.mcap")
    with pytest.raises(BagReadError, match=r"sqlite3 storage is not supported \(MCAP only\)"):
        bag_info(bag)
    for argv in (["bag", "info", str(bag)], ["replay", str(bag)], ["view", str(bag), "--save", str(tmp_path / "v.rrd")]):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "sqlite3 storage is not supported (MCAP only)" in err and "not an MCAP file" not in err, argv


def test_read_messages_matches_topic_names_both_ways(tmp_path):
    foreign = _foreign_bag(tmp_path / "foreign")  # stores AAA, ns/BBB, /CCC
    assert {m.topic for m in rn.read_messages(str(foreign), topics=["/AAA", "CCC"])} == {"AAA", "/CCC"}
    with BagWriter(tmp_path / "ours") as bag:  # stores /clock
        bag.add_topic("clock", "rosgraph_msgs/msg/Clock")
        bag.write("clock", T0, _clock(T0))
    assert [m.topic for m in rn.read_messages(str(tmp_path / "ours"), topics=["clock"])] == ["/clock"]
