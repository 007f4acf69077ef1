"""Reading bags back: messages, a summary (`bag_info`) and `repair` of a truncated file.

A finalized file is read through its summary and indexes (messages in log-time order).  A file
without footer (the writer was killed, or the disk filled) is scanned record by record from the
start: every complete chunk is readable; the scan stops at the first record that is cut or fails
its CRC, and says where.
"""
from __future__ import annotations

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

    @property
    def duration_ns(self) -> int:
        return 0 if self.start_ns is None else self.end_ns - self.start_ns

    def to_dict(self) -> dict:
        d = asdict(self)
        d["duration_ns"] = self.duration_ns
        return d


def mcap_file(path) -> Path:
    """The .mcap file of a bag folder (from metadata.yaml, else the only .mcap in it) or a .mcap path."""
    p = Path(path)
    if p.is_file():
        return p
    if not p.is_dir():
        raise BagReadError(f"no bag at {p}")
    meta = p / "metadata.yaml"
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            f = p / Path(info["relative_file_paths"][0]).name
            if f.is_file():
                return f
        except (yaml.YAMLError, KeyError, IndexError, TypeError):
            pass  # a broken metadata.yaml: fall back to the file in the folder
    files = sorted(p.glob("*.mcap"))
    if len(files) != 1:
        raise BagReadError(f"{p}: expected one .mcap file in the bag folder, found {len(files)}")
    return files[0]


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
        if f.read(8) != MAGIC:
            raise BagReadError("not an MCAP file (no magic at the start)")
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


def read_messages(path, topics: Iterable[str] | None = None, start_ns: int | None = None,
                  end_ns: int | None = None) -> Iterator[BagMessage]:
    """Messages of a bag (folder or .mcap) with start_ns <= log time < end_ns, on `topics` (all if None).
    A finalized file gives them in log-time order; an unfinalized one in file order, up to where it
    stops being readable."""
    topics = None if topics is None else set(topics)
    with open(mcap_file(path), "rb") as f:
        if not is_finalized(f):
            yield from _scan_messages(f, topics, start_ns, end_ns)
            return
        f.seek(0)
        reader = make_reader(f)
        for schema, channel, msg in reader.iter_messages(topics=topics, starting_at=start_ns,
                                                         ending_before=end_ns, log_time_order=True):
            yield BagMessage(channel.topic, schema.name if schema else "", msg.log_time, msg.publish_time,
                             bytes(msg.data))


def _topic_info(ch: Channel, schemas: dict[int, Schema], count: int) -> TopicInfo:
    s = schemas.get(ch.schema_id)
    return TopicInfo(ch.topic, s.name if s else "", count, ch.metadata.get("offered_qos_profiles", ""),
                     ch.metadata.get("topic_type_hash", ""))


def bag_info(path) -> BagInfo:
    """Summary of a bag (folder or .mcap): topics with types, counts and offered QoS, times, whether the
    file was finalized and, if not, what is readable and where it stops."""
    file = mcap_file(path)
    folder = file.parent if Path(path).is_dir() else None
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


def default_repair_folder(path) -> Path:
    file = mcap_file(path)
    base = file.parent if Path(path).is_dir() else file.with_suffix("")
    return base.with_name(base.name + "_repaired")


def repair(path, out=None, *, chunk_size: int = 1 << 20, compression: str = "zstd") -> BagInfo:
    """Rewrite what is readable of a bag (typically truncated: no footer, cut mid-chunk) into a new,
    finalized bag folder `out` (default: <bag>_repaired next to it), with the file's own schemas, QoS and
    type hashes.  The input is never modified.  Returns bag_info of the new bag."""
    file = mcap_file(path)
    out = Path(out) if out is not None else default_repair_folder(path)
    if out.resolve() == file.parent.resolve():
        raise BagWriteError(f"cannot repair {path} into its own folder")
    with open(file, "rb") as f:
        scan = _Scan(f)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        with BagWriter(out, chunk_size=chunk_size, compression=compression,
                       custom_data={"repaired_from": str(file)}) as bag:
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
