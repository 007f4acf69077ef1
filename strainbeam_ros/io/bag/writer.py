"""BagWriter: a rosbag2 (Jazzy) bag folder, DIR/metadata.yaml + DIR/<name>_0.mcap (+ <name>_1.mcap ... when
split by size or duration, as rosbag2 splits), from raw CDR bytes.

Loss bound after SIGKILL: the file is written without a user-space buffer, so every completed chunk
(with its message indexes) is in the kernel the moment it is finished; only the open chunk is lost.
A chunk is finished before a message that would make it exceed `chunk_size` bytes (uncompressed) or
span `max_chunk_duration_ns` or more of log time (max - min over its messages), so what is lost is
the messages of less than `max_chunk_duration_ns` of log (= sim) time, all received last.  No fsync:
a power cut can lose more.
"""
from __future__ import annotations

import errno
import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from . import types
from .mcapfile import McapFile

ROS_DISTRO = "jazzy"
BAG_VERSION = 9
INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it
COMPRESSIONS = ("none", "zstd", "lz4")
MESSAGE_RECORD_OVERHEAD = 31  # opcode, length, channel id, sequence, log and publish time
# rosbag2_storage_mcap's presets (zstd "fastest" / "slowest"); fastwrite stays chunked here: the
# SIGKILL loss bound needs chunks
PRESETS = {"zstd_fast": {"compression": "zstd", "level": 1},
           "zstd_small": {"compression": "zstd", "level": 19, "chunk_size": 4 << 20},
           "fastwrite": {"compression": "none"}, "none": {}}


class BagWriteError(RuntimeError):
    """The bag cannot be written (unwritable folder, existing bag, disk full): one clear line."""


def qos_profile(history: str = "unknown", depth: int = 0, reliability: str = "reliable",
                durability: str = "volatile", deadline=INFINITE, lifespan=INFINITE, liveliness: str = "automatic",
                liveliness_lease_duration=INFINITE, avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) writes it: enum values as strings, durations
    as {sec, nsec}.  The defaults are what discovery reports of a reliable, volatile, keep_last(10)
    publisher (DDS does not announce history and depth, so rosbag2 records unknown / 0)."""
    return {"history": history, "depth": int(depth), "reliability": reliability, "durability": durability,
            "deadline": dict(deadline), "lifespan": dict(lifespan), "liveliness": liveliness,
            "liveliness_lease_duration": dict(liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions)}


def qos_yaml(profiles: list[dict]) -> str:
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False)


DEFAULT_QOS_YAML = qos_yaml([qos_profile()])


def absolute_topic(topic: str) -> str:
    """Bags hold fully qualified names, as rosbag2 records them from the graph: 'beam/poses' -> '/beam/poses'."""
    return topic if topic.startswith("/") else "/" + topic


def _why(e: OSError) -> str:
    if e.errno in (errno.ENOSPC, errno.EDQUOT):
        return "disk full"
    if e.errno == errno.EFBIG:
        return "file too large for this file system or process limit"
    return e.strerror or str(e)


class _Sink:
    """The file, unbuffered: each write reaches the kernel at once (nothing lost in a Python buffer at
    SIGKILL); OSError becomes BagWriteError naming the file and the cause."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o644)
        except FileExistsError:
            raise BagWriteError(f"cannot write bag file {path}: it already exists") from None
        except OSError as e:
            raise BagWriteError(f"cannot create bag file {path}: {_why(e)}") from None
        self.pos = 0
        self.failed = False

    def write(self, data) -> int:
        view = memoryview(data).cast("B")
        try:
            while view:
                n = os.write(self.fd, view)
                self.pos += n
                view = view[n:]
        except OSError as e:
            self.failed = True
            raise BagWriteError(f"cannot write bag file {self.path}: {_why(e)} (at {self.pos} bytes; "
                                f"`strainbeam bag repair` recovers what was written)") from None
        return len(data)

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        pass  # nothing buffered here

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


@dataclass
class _Topic:
    name: str
    type_name: str
    qos_yaml: str
    type_hash: str
    channel_id: int  # the same in every file: topics are added to each file in the same order
    count: int = 0
    schema: str = ""


@dataclass
class _Stats:
    count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    topics: dict[str, _Topic] = field(default_factory=dict)


@dataclass
class _File:
    """One file of a (possibly split) bag: name and what it holds."""
    name: str
    count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None

    def add(self, t: int) -> None:
        self.count += 1
        self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
        self.end_ns = t if self.end_ns is None else max(self.end_ns, t)


def metadata_dict(files, topics: list[_Topic], count: int, start_ns: int | None, end_ns: int | None,
                  custom_data: dict | None = None) -> dict:
    """rosbag2_bagfile_information (version 9).  `files`: a file name (one-file bag) or the _File list of
    a split bag, in order (relative_file_paths and files, each with its own start, duration, count).
    compression_* stay empty: MCAP chunk compression is a storage setting, not rosbag2 file/message
    compression."""
    if isinstance(files, str):
        files = [_File(files, count, start_ns, end_ns)]
    start = start_ns or 0
    duration = (end_ns - start_ns) if count else 0
    return {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": "cdr",
                                "offered_qos_profiles": yaml.safe_load(t.qos_yaml) or [],
                                "type_description_hash": t.type_hash},
             "message_count": t.count} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.name for f in files],
        "files": [{"path": f.name, "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                   "duration": {"nanoseconds": (f.end_ns - f.start_ns) if f.count else 0},
                   "message_count": f.count} for f in files],
        "custom_data": custom_data or None,
        "ros_distro": ROS_DISTRO,
    }


def write_metadata_yaml(folder: Path, info: dict) -> None:
    """metadata.yaml, replaced atomically so a reader never sees half of it."""
    tmp = folder / ".metadata.yaml.tmp"
    try:
        tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
        os.replace(tmp, folder / "metadata.yaml")
    except OSError as e:
        raise BagWriteError(f"cannot write {folder / 'metadata.yaml'}: {_why(e)}") from None


class BagWriter:
    """A rosbag2 bag folder being written.  Use as a context manager; close() finalizes the MCAP
    (summary, statistics, indexes, the rosbag2 metadata record) and writes metadata.yaml.

        with BagWriter("run1") as bag:
            bag.add_topic("beam/poses", "geometry_msgs/msg/PoseArray")
            bag.write("beam/poses", t_ns, serialize_message(msg))
    """

    def __init__(self, path, *, chunk_size: int = 1 << 20, compression: str = "zstd", storage_preset=None,
                 max_chunk_duration_ns: int = 1_000_000_000, custom_data: dict | None = None,
                 max_bagfile_size: int = 0, max_bagfile_duration_ns: int = 0):
        """`max_bagfile_size` (bytes) and `max_bagfile_duration_ns` split the bag over several files as
        rosbag2 does (`ros2 bag record --max-bag-size/--max-bag-duration`; 0 = no split): before a
        message is written, a new file <name>_<N+1>.mcap is started if the current one is at least
        max_bagfile_size bytes on disk, or if the message's log time is more than max_bagfile_duration_ns
        after the current file's first message.  Every file is a complete MCAP file (all schemas and
        channels, its own summary and rosbag2 metadata record); metadata.yaml lists them in order."""
        level = None
        if storage_preset is not None:
            if storage_preset not in PRESETS:
                raise ValueError(f"unknown storage preset {storage_preset!r} (known: {', '.join(PRESETS)})")
            compression = PRESETS[storage_preset].get("compression", compression)
            chunk_size = PRESETS[storage_preset].get("chunk_size", chunk_size)
            level = PRESETS[storage_preset].get("level")
        if compression not in COMPRESSIONS:
            raise ValueError(f"unknown compression {compression!r} (known: none, zstd, lz4)")
        if chunk_size <= 0 or max_chunk_duration_ns <= 0:
            raise ValueError("chunk_size and max_chunk_duration_ns must be positive")
        if max_bagfile_size < 0 or max_bagfile_duration_ns < 0:
            raise ValueError("max_bagfile_size and max_bagfile_duration_ns must be >= 0 (0: no split)")
        self.max_bagfile_size = int(max_bagfile_size)
        self.max_bagfile_duration_ns = int(max_bagfile_duration_ns)
        self._level = level
        self.folder = Path(path)
        self.compression = "" if compression == "none" else compression  # as MCAP names it
        self.chunk_size = int(chunk_size)
        self.max_chunk_duration_ns = int(max_chunk_duration_ns)
        self.custom_data = dict(custom_data or {})
        self._make_folder()
        self._schemas: dict[str, int] = {}
        self._stats = _Stats()
        self._closed = False
        self.files: list[_File] = []
        self._open_file()

    def _open_file(self) -> None:
        """Start file <name>_<N>.mcap (rosbag2's naming), with every topic added so far."""
        f = _File(f"{self.folder.name}_{len(self.files)}.mcap")
        self.file_name, self.file = f.name, self.folder / f.name
        self._sink = _Sink(self.file)
        try:
            self._mcap = McapFile(self._sink, profile="ros2", library="strainbeam_ros", compression=self.compression,
                                  level=self._level)
            self.files.append(f)
            self._schemas = {}
            for t in self._stats.topics.values():
                self._add_channel(t.name, t.type_name, t.schema, t.qos_yaml, t.type_hash)
        except BagWriteError:
            self._sink.close()
            raise

    def _add_channel(self, topic: str, type_name: str, schema: str, qos: str, type_hash: str) -> int:
        if type_name not in self._schemas:
            self._schemas[type_name] = self._call(self._mcap.add_schema, type_name, "ros2msg", schema.encode())
        return self._call(self._mcap.add_channel, topic, "cdr", self._schemas[type_name],
                          {"offered_qos_profiles": qos, "topic_type_hash": type_hash})

    def _close_file(self) -> None:
        """Finalize the current file: its rosbag2 metadata record (the bag so far), summary, footer."""
        self._mcap.flush_chunk()
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(self.metadata(), sort_keys=False)})
        self._mcap.finish()
        self._sink.close()

    def _should_split(self, log_time_ns: int) -> bool:
        """rosbag2's SequentialWriter::should_split_bagfile: size on disk >= max, or the message more
        than the max duration after the file's first message."""
        f = self.files[-1]
        if not f.count:
            return False
        if self.max_bagfile_size and self._sink.tell() >= self.max_bagfile_size:
            return True
        return bool(self.max_bagfile_duration_ns) and log_time_ns - f.start_ns > self.max_bagfile_duration_ns

    def split(self) -> None:
        """Close the current file and go on in the next one (as rosbag2's split_bagfile)."""
        self._call(lambda: None)
        self._close_file()
        self._open_file()

    def _make_folder(self) -> None:
        f = self.folder
        if f.exists() and not f.is_dir():
            raise BagWriteError(f"cannot write bag {f}: it exists and is not a folder")
        if f.is_dir() and any(f.iterdir()):
            raise BagWriteError(f"cannot write bag {f}: the folder exists and is not empty")
        try:
            f.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise BagWriteError(f"cannot create bag folder {f}: {_why(e)}") from None
        if not os.access(f, os.W_OK | os.X_OK):
            raise BagWriteError(f"cannot write bag {f}: the folder is not writable")

    def _call(self, fn, *args, **kw):
        if self._closed:
            raise BagWriteError(f"bag {self.folder} is closed")
        if self._sink.failed:
            raise BagWriteError(f"bag {self.folder} stopped at an earlier write error")
        return fn(*args, **kw)

    @property
    def message_count(self) -> int:
        return self._stats.count

    @property
    def topics(self) -> dict[str, str]:
        """topic -> type name of the topics added so far."""
        return {t.name: t.type_name for t in self._stats.topics.values()}

    def add_topic(self, topic: str, type_name: str, qos_profiles: str | None = None, *,
                  schema: str | None = None, type_hash: str | None = None) -> None:
        """Register a topic of `type_name` ('pkg/msg/Type').  The schema text and RIHS01 hash come from
        the installed interface files unless given (repair passes the file's own).  `qos_profiles`: the
        offered QoS profiles as rosbag2's YAML text (default DEFAULT_QOS_YAML).  Raises
        types.UnknownTypeError for a type that is not installed."""
        type_name = types.full_name(type_name)
        topic = absolute_topic(topic)
        old = self._stats.topics.get(topic)
        if old is not None:
            if old.type_name != type_name:
                raise ValueError(f"topic {topic} already has type {old.type_name}, not {type_name}")
            return
        text = schema if schema is not None else types.schema_text(type_name)
        h = type_hash if type_hash is not None else types.type_hash(type_name)
        q = qos_profiles if qos_profiles is not None else DEFAULT_QOS_YAML
        cid = self._add_channel(topic, type_name, text, q, h)
        self._stats.topics[topic] = _Topic(topic, type_name, q, h, cid, schema=text)

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR, with its 4-byte encapsulation header) message."""
        t = self._stats.topics.get(topic) or self._stats.topics.get(absolute_topic(topic))
        if t is None:
            raise KeyError(f"topic {topic!r} was not added to bag {self.folder}")
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ValueError(f"log time must be >= 0 ns, got {log_time_ns}")
        if (self.max_bagfile_size or self.max_bagfile_duration_ns) and self._should_split(log_time_ns):
            self.split()
        m = self._mcap
        # finish the open chunk first if this message would make it too big or span too long
        if m.chunk_messages and (
                len(m.chunk) + len(data) + MESSAGE_RECORD_OVERHEAD > self.chunk_size
                or max(m.chunk_end_ns, log_time_ns) - min(m.chunk_start_ns, log_time_ns) >= self.max_chunk_duration_ns):
            self.flush()
        if self._closed or self._sink.failed:
            self._call(lambda: None)  # raises the reason
        m.add_message(t.channel_id, log_time_ns, log_time_ns if publish_time_ns is None else int(publish_time_ns),
                      data)
        s = self._stats
        self.files[-1].add(log_time_ns)
        t.count += 1
        s.count += 1
        s.start_ns = log_time_ns if s.start_ns is None else min(s.start_ns, log_time_ns)
        s.end_ns = log_time_ns if s.end_ns is None else max(s.end_ns, log_time_ns)

    def flush(self) -> None:
        """Finish the open chunk now (it is then safe from a SIGKILL)."""
        self._call(self._mcap.flush_chunk)

    def metadata(self) -> dict:
        s = self._stats
        return metadata_dict(self.files, list(s.topics.values()), s.count, s.start_ns, s.end_ns,
                             self.custom_data)

    def close(self) -> None:
        """Finalize: the rosbag2 metadata record, summary and footer, then metadata.yaml.  Idempotent.
        After a write error the file is left as it is (repair reads it) and only the descriptor is closed."""
        if self._closed:
            return
        try:
            if not self._sink.failed:
                self._close_file()
                self._closed = True
                write_metadata_yaml(self.folder, self.metadata())
        finally:
            self._closed = True
            self._sink.close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
