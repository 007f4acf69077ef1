"""Reading bags back: messages, a summary (`bag_info`) and `repair` of a truncated file.

A finalized file is read through its summary and indexes (messages in log-time order).  A file
without footer (the writer was killed, or the disk filled) is scanned record by record from the
start: every complete chunk is readable; the scan stops at the first record that is cut or fails
its CRC, and says where.
"""
from __future__ import annotations

import heapq
import io
import struct
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from .writer import BagWriteError, BagWriter

MAGIC = b"\x89MCAP0\r\n"
FOOTER_LEN = 1 + 8 + 20  # opcode, length, summary start, summary offset start, crc


class BagReadError(ValueError):
    """Not a bag, or not readable at all (no MCAP header)."""


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class TopicInfo:
    topic: str
    type_name: str
    message_count: int
    offered_qos_profiles: str
    type_hash: str
    first_ns: int | None = None
    last_ns: int | None = None


@dataclass
class BagInfo:
    """What a bag holds.  For an unfinalized file: what is readable, and where and why reading stops."""
    path: str  # the .mcap file
    folder: str | None  # the bag folder, if the file is in one
    finalized: bool  # footer and summary present
    metadata_yaml: bool  # the folder has a metadata.yaml
    file_size: int
    readable_bytes: int  # bytes from the start holding complete records
    stop_reason: str | None  # why reading stops before the end (None: read to the end)
    message_count: int
    chunk_count: int
    start_ns: int | None
    end_ns: int | None
    compression: str
    library: str
    profile: str
    topics: list[TopicInfo] = field(default_factory=list)
    files: list[str] = field(default_factory=list)  # every file read, in order (split bags: several)
    missing_files: list[str] = field(default_factory=list)  # listed in metadata.yaml, not in the folder

    @property
    def duration_ns(self) -> int:
        return 0 if self.start_ns is None else self.end_ns - self.start_ns

    def to_dict(self) -> dict:
        d = asdict(self)
        d["duration_ns"] = self.duration_ns
        return d


SQLITE_MAGIC = b"SQLite format 3\x00"
SQLITE_UNSUPPORTED = "sqlite3 storage is not supported (MCAP only)"


class MissingBagFileWarning(UserWarning):
    """metadata.yaml lists a file the bag folder does not have: the rest is read without it."""


def _split_index(f: Path) -> tuple:
    """<name>_<N>.mcap sorts by N (rosbag2's split naming), then by name."""
    stem = f.stem
    head, _, tail = stem.rpartition("_")
    return (0, head, int(tail)) if head and tail.isdigit() else (1, stem, 0)


def _metadata(p: Path) -> dict | None:
    meta = p / "metadata.yaml"
    if not meta.is_file():
        return None
    try:
        info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
        return info if isinstance(info, dict) else None
    except (yaml.YAMLError, KeyError, TypeError, OSError, UnicodeDecodeError):
        return None  # a broken metadata.yaml: fall back to the files in the folder


def _check_storage(p: Path, info: dict | None) -> None:
    storage = str((info or {}).get("storage_identifier") or "")
    if storage == "sqlite3" or (not any(p.glob("*.mcap")) and any(p.glob("*.db3"))):
        raise BagReadError(f"{p}: {SQLITE_UNSUPPORTED}")


def bag_files(path) -> tuple[list[Path], list[str]]:
    """(the .mcap files of a bag in order, the names metadata.yaml lists that are missing).

    A .mcap path is itself.  A folder: every entry of metadata.yaml's relative_file_paths, in order
    (split bags), else (no or unreadable metadata.yaml, e.g. a killed recorder) its .mcap files by
    rosbag2's <name>_<N> index.  A sqlite3 bag (.db3) is a BagReadError saying so."""
    p = Path(path)
    if p.is_file():
        if p.suffix == ".db3":
            raise BagReadError(f"{p}: {SQLITE_UNSUPPORTED}")
        return [p], []
    if not p.is_dir():
        raise BagReadError(f"{p}: is not a regular file, not a bag file" if p.exists() else f"no bag at {p}")
    info = _metadata(p)
    _check_storage(p, info)
    listed = (info or {}).get("relative_file_paths") or []
    if isinstance(listed, list) and listed:
        files, missing = [], []
        for name in listed:
            f = p / Path(str(name)).name  # rosbag2 once wrote "<folder>/<file>": the folder is this one
            (files if f.is_file() else missing).append(f if f.is_file() else str(name))
        if files:
            return files, missing
    files = sorted(p.glob("*.mcap"), key=_split_index)
    if not files:
        raise BagReadError(f"{p}: expected one .mcap file (or a split bag's <name>_<N>.mcap files) in the bag "
                           f"folder, found none")
    odd = next((f for f in files if not f.is_file()), None)
    if odd is not None:  # a FIFO or a device would block the reader or never end
        raise BagReadError(f"{odd}: is not a regular file, not a bag file")
    return files, []


def mcap_file(path) -> Path:
    """The first .mcap file of a bag (folder or .mcap path); bag_files() gives all of a split bag."""
    return bag_files(path)[0][0]


def _warn_missing(path, missing) -> None:
    if missing:
        import warnings

        warnings.warn(MissingBagFileWarning(missing_files_message(path, missing)), stacklevel=3)


def missing_files_message(path, missing) -> str:
    return (f"bag {path}: metadata.yaml lists {len(missing)} file{'s' if len(missing) > 1 else ''} not in the "
            f"folder ({', '.join(missing)}); their messages are missing")


def is_finalized(f) -> bool:
    """Footer and closing magic at the end of the file."""
    size = f.seek(0, io.SEEK_END)
    if size < 2 * len(MAGIC) + FOOTER_LEN:
        return False
    f.seek(size - len(MAGIC) - FOOTER_LEN)
    tail = f.read()
    return tail[-8:] == MAGIC and tail[0] == Opcode.FOOTER and struct.unpack_from("<Q", tail, 1)[0] == 20


class _Scan:
    """Records of a file read front to back, chunks opened; `stop_reason`/`readable_bytes` after it ends."""

    def __init__(self, f):
        self.f = f
        self.file_size = f.seek(0, io.SEEK_END)
        self.readable_bytes = 0
        self.stop_reason: str | None = None
        self.header: Header | None = None
        self.chunk_count = 0
        self.compression = ""
        self.footer = False

    def records(self) -> Iterator:
        f = self.f
        f.seek(0)
        head = f.read(len(SQLITE_MAGIC))
        if head.startswith(SQLITE_MAGIC):
            raise BagReadError(SQLITE_UNSUPPORTED)
        if head[:8] != MAGIC:
            raise BagReadError("not an MCAP file (no magic at the start)")
        f.seek(8)
        pos = 8
        self.readable_bytes = pos
        while True:
            head = f.read(9)
            if not head:
                self.stop_reason = "the file ends without a footer (not finalized)"
                return
            if len(head) < 9:
                self.stop_reason = f"record header cut at byte {pos}"
                return
            op, length = head[0], struct.unpack_from("<Q", head, 1)[0]
            body = f.read(length) if length <= self.file_size - pos - 9 else None
            if body is None or len(body) < length:
                have = self.file_size - pos - 9
                name = Opcode(op).name.lower() if op in Opcode._value2member_map_ else f"opcode 0x{op:02x}"
                self.stop_reason = f"{name} record at byte {pos} is cut: {max(have, 0)} of {length} bytes present"
                return
            stream = ReadDataStream(io.BytesIO(body))
            if op == Opcode.HEADER:
                self.header = Header.read(stream)
            elif op == Opcode.CHUNK:
                chunk = Chunk.read(stream)
                try:
                    inner = breakup_chunk(chunk, validate_crc=True)
                except Exception as e:  # corrupt data (crc, zstd frame): nothing after it is trusted
                    self.stop_reason = f"chunk at byte {pos} is unreadable: {e}"
                    return
                self.chunk_count += 1
                self.compression = chunk.compression
                pos += 9 + length
                self.readable_bytes = pos
                yield from inner
                continue
            elif op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA):
                cls = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.METADATA: Metadata}.get(op)
                rec = Message.read(stream, length) if op == Opcode.MESSAGE else cls.read(stream)
                pos += 9 + length
                self.readable_bytes = pos
                yield rec
                continue
            elif op == Opcode.FOOTER:
                self.footer = True
                self.readable_bytes = pos + 9 + length + len(MAGIC)
                return
            pos += 9 + length
            self.readable_bytes = pos


def _scan_messages(f, topics, start_ns, end_ns, scan: _Scan | None = None) -> Iterator[BagMessage]:
    scan = scan or _Scan(f)
    schemas: dict[int, str] = {}
    channels: dict[int, Channel] = {}
    for rec in scan.records():
        if isinstance(rec, Schema):
            schemas[rec.id] = rec.name
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None or (topics is not None and ch.topic not in topics):
                continue
            if (start_ns is not None and rec.log_time < start_ns) or (end_ns is not None and rec.log_time >= end_ns):
                continue
            yield BagMessage(ch.topic, schemas.get(ch.schema_id, ""), rec.log_time, rec.publish_time, bytes(rec.data))


def _file_messages(file: Path, topics, start_ns, end_ns) -> Iterator[BagMessage]:
    with open(file, "rb") as f:
        if not is_finalized(f):
            yield from _scan_messages(f, topics, start_ns, end_ns)
            return
        f.seek(0)
        reader = make_reader(f)
        for schema, channel, msg in reader.iter_messages(topics=topics, starting_at=start_ns,
                                                         ending_before=end_ns, log_time_order=True):
            yield BagMessage(channel.topic, schema.name if schema else "", msg.log_time, msg.publish_time,
                             bytes(msg.data))


def read_messages(path, topics: Iterable[str] | None = None, start_ns: int | None = None,
                  end_ns: int | None = None, *, warn_missing: bool = True) -> Iterator[BagMessage]:
    """Messages of a bag (folder or .mcap) with start_ns <= log time < end_ns, on `topics` (all if None).
    Every file of a split bag is read (metadata.yaml's order); a listed file that is missing is a
    MissingBagFileWarning (unless warn_missing is False).  Finalized files give their messages in log-time order (merged across files);
    an unfinalized one in file order, up to where it stops being readable."""
    files, missing = bag_files(path)
    if warn_missing:
        _warn_missing(path, missing)
    if topics is not None:  # `beam/state` and `/beam/state` name the same topic, however the bag spells it
        topics = set(topics)
        spelled = {_absolute(t): t for t in topic_schemas(path)}
        topics |= {spelled[_absolute(t)] for t in topics if _absolute(t) in spelled}
    if len(files) == 1:
        yield from _file_messages(files[0], topics, start_ns, end_ns)
        return
    finalized = []
    for file in files:
        with open(file, "rb") as f:
            finalized.append(is_finalized(f))
    if all(finalized):
        yield from heapq.merge(*(_file_messages(f, topics, start_ns, end_ns) for f in files),
                               key=lambda m: m.log_time_ns)
        return
    for file in files:  # a cut file (the last one, typically): file order, as far as it is readable
        yield from _file_messages(file, topics, start_ns, end_ns)


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def topic_schemas(path) -> dict[str, tuple[str, str]]:
    """{topic: (type name, ros2msg schema text)} over every file of a bag (cut files included)."""
    out: dict[str, tuple[str, str]] = {}
    for file in bag_files(path)[0]:
        with open(file, "rb") as f:
            if is_finalized(f):
                f.seek(0)
                summary = make_reader(f).get_summary()
                if summary is not None:
                    for ch in summary.channels.values():
                        sc = summary.schemas.get(ch.schema_id)
                        if sc is not None:
                            out.setdefault(ch.topic, (sc.name, sc.data.decode()))
                    continue
            schemas = {}
            for rec in _Scan(f).records():
                if isinstance(rec, Schema):
                    schemas[rec.id] = (rec.name, rec.data.decode())
                elif isinstance(rec, Channel) and rec.schema_id in schemas:
                    out.setdefault(rec.topic, schemas[rec.schema_id])
                elif isinstance(rec, Message):
                    break  # schemas and channels come first
    return out


def _topic_info(ch: Channel, schemas: dict[int, Schema], count: int) -> TopicInfo:
    s = schemas.get(ch.schema_id)
    return TopicInfo(ch.topic, s.name if s else "", count, ch.metadata.get("offered_qos_profiles", ""),
                     ch.metadata.get("topic_type_hash", ""))


def _file_info(file: Path, folder) -> BagInfo:
    """bag_info of one file."""
    with open(file, "rb") as f:
        finalized = is_finalized(f)
        size = f.seek(0, io.SEEK_END)
        if finalized:
            f.seek(0)
            reader = make_reader(f)
            header = reader.get_header()
            summary = reader.get_summary()
            st = summary.statistics
            counts = dict(st.channel_message_counts) if st else {}
            compression = next((c.compression for c in summary.chunk_indexes), "")
            topics = [_topic_info(ch, summary.schemas, counts.get(cid, 0)) for cid, ch in summary.channels.items()]
            n = st.message_count if st else 0
            return BagInfo(str(file), str(folder) if folder else None, True,
                           bool(folder and (folder / "metadata.yaml").is_file()), size, size, None, n,
                           len(summary.chunk_indexes), st.message_start_time if n else None,
                           st.message_end_time if n else None, compression, header.library, header.profile, topics)
        scan = _Scan(f)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        per: dict[int, list] = {}
        for rec in scan.records():
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                c = per.setdefault(rec.channel_id, [0, rec.log_time, rec.log_time])
                c[0] += 1
                c[1] = min(c[1], rec.log_time)
                c[2] = max(c[2], rec.log_time)
        topics = []
        for cid, ch in channels.items():
            n, lo, hi = per.get(cid, (0, None, None))
            t = _topic_info(ch, schemas, n)
            t.first_ns, t.last_ns = lo, hi
            topics.append(t)
        n = sum(v[0] for v in per.values())
        h = scan.header
        return BagInfo(str(file), str(folder) if folder else None, scan.footer,
                       bool(folder and (folder / "metadata.yaml").is_file()), size, scan.readable_bytes,
                       None if scan.footer else scan.stop_reason, n, scan.chunk_count,
                       min((v[1] for v in per.values()), default=None), max((v[2] for v in per.values()), default=None),
                       scan.compression, h.library if h else "", h.profile if h else "", topics)


def bag_info(path) -> BagInfo:
    """Summary of a bag (folder or .mcap): topics with types, counts and offered QoS, times, whether the
    files were finalized and, if not, what is readable and where it stops.  A split bag is summed over
    every file metadata.yaml lists (those missing are named in `missing_files`)."""
    files, missing = bag_files(path)
    folder = files[0].parent if Path(path).is_dir() else None
    parts = [_file_info(f, folder) for f in files]
    if len(parts) == 1:
        info = parts[0]
    else:
        cut = next((i for i in parts if not i.finalized), None)
        topics: dict[str, TopicInfo] = {}
        for i in parts:
            for t in i.topics:
                have = topics.get(t.topic)
                if have is None:
                    topics[t.topic] = TopicInfo(t.topic, t.type_name, t.message_count, t.offered_qos_profiles,
                                                t.type_hash, t.first_ns, t.last_ns)
                    continue
                have.message_count += t.message_count
                if t.first_ns is not None:
                    have.first_ns = t.first_ns if have.first_ns is None else min(have.first_ns, t.first_ns)
                    have.last_ns = t.last_ns if have.last_ns is None else max(have.last_ns, t.last_ns)
        starts = [i.start_ns for i in parts if i.start_ns is not None]
        ends = [i.end_ns for i in parts if i.end_ns is not None]
        readable = 0
        for i in parts:  # bytes from the start of the bag's files, in order, up to the first cut
            readable += i.readable_bytes
            if not i.finalized:
                break
        info = BagInfo(str(files[0]), parts[0].folder, cut is None, parts[0].metadata_yaml,
                       sum(i.file_size for i in parts), readable,
                       None if cut is None else f"{Path(cut.path).name}: {cut.stop_reason}",
                       sum(i.message_count for i in parts), sum(i.chunk_count for i in parts),
                       min(starts, default=None), max(ends, default=None),
                       next((i.compression for i in parts if i.compression), ""), parts[0].library,
                       parts[0].profile, list(topics.values()))
    info.files = [str(f) for f in files]
    info.missing_files = [str(m) for m in missing]
    return info


def default_repair_folder(path) -> Path:
    file = mcap_file(path)
    base = file.parent if Path(path).is_dir() else file.with_suffix("")
    return base.with_name(base.name + "_repaired")


def repair(path, out=None, *, chunk_size: int = 1 << 20, compression: str = "zstd") -> BagInfo:
    """Rewrite what is readable of a bag (typically truncated: no footer, cut mid-chunk) into a new,
    finalized bag folder `out` (default: <bag>_repaired next to it), with the files' own schemas, QoS and
    type hashes; every file of a split bag goes into the one new file.  The input is never modified.
    Returns bag_info of the new bag."""
    files, _ = bag_files(path)
    file = files[0]
    out = Path(out) if out is not None else default_repair_folder(path)
    if out.resolve() == file.parent.resolve():
        raise BagWriteError(f"cannot repair {path} into its own folder")
    with BagWriter(out, chunk_size=chunk_size, compression=compression,
                   custom_data={"repaired_from": str(file if len(files) == 1 else file.parent)}) as bag:
        for each in files:
            with open(each, "rb") as f:
                scan = _Scan(f)
                schemas: dict[int, Schema] = {}
                channels: dict[int, Channel] = {}
                for rec in scan.records():
                    if isinstance(rec, Schema):
                        schemas[rec.id] = rec
                    elif isinstance(rec, Channel) and rec.schema_id in schemas:
                        channels[rec.id] = rec
                        s = schemas[rec.schema_id]
                        bag.add_topic(rec.topic, s.name, rec.metadata.get("offered_qos_profiles"),
                                      schema=s.data.decode(), type_hash=rec.metadata.get("topic_type_hash", ""))
                    elif isinstance(rec, Message) and rec.channel_id in channels:
                        bag.write(channels[rec.channel_id].topic, rec.log_time, rec.data, rec.publish_time)
    return bag_info(out)
