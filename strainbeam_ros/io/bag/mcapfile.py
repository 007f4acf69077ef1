"""A chunked MCAP writer with a fast message path (the mcap package's writer costs ~20 us a message,
too much for a solver that records every step in-process).

Layout, as the MCAP spec and rosbag2's writer have it: magic, Header, then Schema and Channel records
(written at once, outside chunks, so a cut file still types every topic), Chunks each followed by its
MessageIndex records, Metadata; then DataEnd, a summary (schemas, channels, Statistics, ChunkIndexes,
MetadataIndexes, SummaryOffsets), Footer, magic.  Records other than messages and message indexes are
encoded by mcap.records.  Every chunk goes to the sink in one write.
"""
from __future__ import annotations

import struct
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex, Schema,
                          Statistics, SummaryOffset)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_INDEX = struct.Struct("<BQHI")  # opcode, record length, channel id, byte length of the entries


def _encode(*records) -> bytes:
    b = RecordBuilder()
    for r in records:
        r.write(b)
    return b.end()


def _compressor(compression: str, level: int | None):
    if compression == "zstd":
        import zstandard

        c = zstandard.ZstdCompressor(level=3 if level is None else level)
        return c.compress
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.compress
    return None


class McapFile:
    """Writes one MCAP file to `sink` (write(bytes) -> int, tell()); finish() writes the summary."""

    def __init__(self, sink, *, profile: str = "ros2", library: str = "", compression: str = "zstd",
                 level: int | None = None):
        self.sink = sink
        self.compression = compression
        self._compress = _compressor(compression, level)
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        self.counts: dict[int, int] = {}
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self._reset_chunk()
        self.sink.write(MAGIC + _encode(Header(profile=profile, library=library)))

    def _reset_chunk(self) -> None:
        self.chunk = bytearray()
        self.chunk_messages = 0
        self.chunk_start_ns = 0
        self.chunk_end_ns = 0
        self._index: dict[int, list[int]] = {}  # channel -> [log time, offset, log time, offset, ...]

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        s = Schema(id=len(self.schemas) + 1, name=name, encoding=encoding, data=data)
        self.sink.write(_encode(s))
        self.schemas.append(s)
        return s.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        c = Channel(id=len(self.channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                    metadata=dict(metadata))
        self.sink.write(_encode(c))
        self.channels.append(c)
        self.counts[c.id] = 0
        return c.id

    def add_message(self, channel_id: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Into the open chunk (memory); flush_chunk() writes it."""
        chunk = self.chunk
        idx = self._index.get(channel_id)
        if idx is None:
            idx = self._index[channel_id] = []
        idx += (log_time, len(chunk))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), channel_id, 0, log_time, publish_time)
        chunk += data
        if self.chunk_messages == 0:
            self.chunk_start_ns = self.chunk_end_ns = log_time
        elif log_time < self.chunk_start_ns:
            self.chunk_start_ns = log_time
        elif log_time > self.chunk_end_ns:
            self.chunk_end_ns = log_time
        self.chunk_messages += 1
        self.counts[channel_id] += 1

    def flush_chunk(self) -> None:
        """Write the open chunk and its message indexes (one write), if it holds messages."""
        if not self.chunk_messages:
            return
        raw = bytes(self.chunk)
        data = self._compress(raw) if self._compress else raw
        rec = _encode(Chunk(compression=self.compression, data=data, message_start_time=self.chunk_start_ns,
                            message_end_time=self.chunk_end_ns, uncompressed_crc=zlib.crc32(raw),
                            uncompressed_size=len(raw)))
        start = self.sink.tell()
        parts, offsets, pos = [rec], {}, start + len(rec)
        for cid, flat in self._index.items():
            n = len(flat) * 8
            part = _INDEX.pack(Opcode.MESSAGE_INDEX, 6 + n, cid, n) + struct.pack(f"<{len(flat)}Q", *flat)
            offsets[cid] = pos
            pos += len(part)
            parts.append(part)
        self.sink.write(b"".join(parts))
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=self.chunk_start_ns, message_end_time=self.chunk_end_ns, chunk_start_offset=start,
            chunk_length=len(rec), message_index_offsets=offsets, message_index_length=pos - start - len(rec),
            compression=self.compression, compressed_size=len(data), uncompressed_size=len(raw)))
        self.message_count += self.chunk_messages
        self.start_ns = self.chunk_start_ns if self.start_ns is None else min(self.start_ns, self.chunk_start_ns)
        self.end_ns = self.chunk_end_ns if self.end_ns is None else max(self.end_ns, self.chunk_end_ns)
        self._reset_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        rec = _encode(Metadata(name=name, metadata=data))
        offset = self.sink.tell()
        self.sink.write(rec)
        self.metadata_indexes.append(MetadataIndex(offset=offset, length=len(rec), name=name))

    def finish(self) -> None:
        """The open chunk, DataEnd, the summary section and the footer."""
        self.flush_chunk()
        self.sink.write(_encode(DataEnd(data_section_crc=0)))
        summary_start = self.sink.tell()
        groups = [(Opcode.SCHEMA, self.schemas), (Opcode.CHANNEL, self.channels),
                  (Opcode.STATISTICS, [Statistics(
                      message_count=self.message_count, schema_count=len(self.schemas),
                      channel_count=len(self.channels), attachment_count=0,
                      metadata_count=len(self.metadata_indexes), chunk_count=len(self.chunk_indexes),
                      message_start_time=self.start_ns or 0, message_end_time=self.end_ns or 0,
                      channel_message_counts={c: n for c, n in self.counts.items() if n})]),
                  (Opcode.CHUNK_INDEX, self.chunk_indexes), (Opcode.METADATA_INDEX, self.metadata_indexes)]
        body, offsets = b"", []
        for opcode, records in groups:
            if records:
                data = _encode(*records)
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(body),
                                             group_length=len(data)))
                body += data
        summary_offset_start = summary_start + len(body)
        body += _encode(*offsets)
        # the footer's CRC covers the summary and the footer's fields up to the CRC itself
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start),
                         zlib.crc32(body))
        self.sink.write(body + _encode(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
                                              summary_crc=crc)) + MAGIC)
