"""A bag's topics as numpy columns: all messages of a topic decoded at once, no rclpy.

Decoding 10 000 BeamState messages one by one in Python (mcap_ros2) takes tens of seconds;
here the CDR layout of a message is worked out once from the file's own ros2msg schema, and
every message with the same layout (the same lengths of every string and sequence, checked
for each message) is read as a column of a 2-D byte array.  Messages of another layout get
their own group, so any message is decoded correctly, only more slowly when layouts vary.

    cols = read_columns(bag, ["/beam/state"])["/beam/state"]
    cols.array("strain")                       # (n, 4 * elements)
    cols.array("node_poses[*].position.x")     # (n, nodes)
    cols.strings("member_names[*]")            # per message: list of str

Little-endian CDR (XCDR1, the ROS 2 default) only.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from .bag import read_messages

PRIMITIVES = {
    "bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2", "uint16": "<u2",
    "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8", "float32": "<f4", "float64": "<f8",
}
_SEPARATOR = re.compile(r"^={10,}\s*$", re.M)
_CONSTANT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\s*=")


class CdrError(ValueError):
    """A message that does not match its schema, or an unsupported encoding."""


@dataclass(frozen=True)
class Field:
    name: str
    base: str  # a primitive, "string", or "pkg/Type"
    array: bool  # sequence or fixed array
    fixed: int | None  # length of a fixed array


def _short(type_name: str) -> str:
    """'pkg/msg/Type' -> 'pkg/Type'."""
    parts = type_name.strip().split("/")
    return f"{parts[0]}/{parts[-1]}" if len(parts) > 1 else parts[0]


def _base_type(token: str, package: str) -> str:
    base = token.split("<=", 1)[0]
    if base in PRIMITIVES or base in ("string", "wstring"):
        return base
    if base == "Header":
        return "std_msgs/Header"
    return _short(base) if "/" in base else f"{package}/{base}"


def parse_schema(type_name: str, text: str) -> dict[str, list[Field]]:
    """ros2msg schema text (root definition, then `MSG: pkg/Type` sections) -> {pkg/Type: fields}."""
    types: dict[str, list[Field]] = {}
    for i, section in enumerate(_SEPARATOR.split(text)):
        lines = section.strip("\n").splitlines()
        name = _short(type_name)
        if i > 0:
            while lines and not lines[0].strip():
                lines.pop(0)
            if not lines or not lines[0].startswith("MSG:"):
                raise CdrError(f"schema of {type_name}: section {i} does not start with 'MSG: pkg/Type'")
            name = _short(lines.pop(0)[4:])
        package = name.split("/")[0]
        fields = []
        for line in lines:
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.split(None, 1)
            if len(parts) < 2:
                raise CdrError(f"schema of {type_name}: cannot read the line {line!r}")
            token, rest = parts
            if _CONSTANT.match(rest):
                continue
            fname = rest.split()[0]
            array, fixed = False, None
            m = re.fullmatch(r"(.+?)\[(<=)?(\d*)\]", token)
            if m:
                token, array = m.group(1), True
                fixed = int(m.group(3)) if m.group(3) and not m.group(2) else None
            fields.append(Field(fname, _base_type(token, package), array, fixed))
        types[name] = fields
    return types


@dataclass
class Layout:
    """Where every value of one message is: leaves path -> (offset, dtype, count); strings path ->
    (offset of the bytes, length without the NUL); lengths: (offset, value) of every length word."""
    size: int
    leaves: dict[str, tuple[int, str, int]] = field(default_factory=dict)
    strings: dict[str, tuple[int, int]] = field(default_factory=dict)
    lengths: list[tuple[int, int]] = field(default_factory=list)
    arrays: set[str] = field(default_factory=set)  # leaves that are primitive arrays (stay 2-D)


def _align(pos: int, n: int) -> int:
    # CDR aligns to the value's size, counted from the end of the 4-byte encapsulation header
    r = (pos - 4) % n
    return pos if r == 0 else pos + n - r


def layout(types: dict[str, list[Field]], root: str, buf: bytes) -> Layout:
    """Walk one serialized message (with its encapsulation header) along the schema."""
    if len(buf) < 4 or buf[1] != 1:
        raise CdrError("only little-endian CDR is supported" if len(buf) >= 4 else "message shorter than its header")
    out = Layout(0)
    n_buf = len(buf)

    def u32(pos: int) -> int:
        if pos + 4 > n_buf:
            raise CdrError(f"message of {n_buf} bytes ends inside a length at byte {pos}")
        v = int.from_bytes(buf[pos:pos + 4], "little")
        out.lengths.append((pos, v))
        return v

    def string(pos: int, path: str) -> int:
        pos = _align(pos, 4)
        n = u32(pos)
        pos += 4
        if pos + n > n_buf:
            raise CdrError(f"string {path} runs past the end of the message")
        out.strings[path] = (pos, max(n - 1, 0))  # the length counts the closing NUL
        return pos + n

    def value(pos: int, base: str, path: str) -> int:
        if base in PRIMITIVES:
            dt = PRIMITIVES[base]
            size = np.dtype(dt).itemsize
            pos = _align(pos, size)
            out.leaves[path] = (pos, dt, 1)
            return pos + size
        if base == "string":
            return string(pos, path)
        if base == "wstring":
            raise CdrError(f"{path}: wstring is not supported")
        if base not in types:
            raise CdrError(f"{path}: type {base} is not in the schema")
        for f in types[base]:
            pos = member(pos, f, f"{path}.{f.name}" if path else f.name)
        return pos

    def member(pos: int, f: Field, path: str) -> int:
        if not f.array:
            return value(pos, f.base, path)
        if f.fixed is not None:
            count = f.fixed
        else:
            pos = _align(pos, 4)
            count = u32(pos)
            pos += 4
        if f.base in PRIMITIVES:
            out.arrays.add(path)
        if f.base in PRIMITIVES and count:
            dt = PRIMITIVES[f.base]
            size = np.dtype(dt).itemsize
            pos = _align(pos, size)
            out.leaves[path] = (pos, dt, count)
            pos += size * count
        elif f.base in PRIMITIVES:
            out.leaves[path] = (pos, PRIMITIVES[f.base], 0)
        else:
            for i in range(count):
                pos = value(pos, f.base, f"{path}[{i}]")
        if pos > n_buf:
            raise CdrError(f"{path} runs past the end of the message ({n_buf} bytes)")
        return pos

    out.size = value(4, _short(root), "")
    if out.size > n_buf:
        raise CdrError(f"message of {n_buf} bytes is shorter than its schema needs ({out.size})")
    return out


@dataclass
class _Group:
    layout: Layout
    rows: np.ndarray  # indices of the messages (into the topic's message order)
    data: np.ndarray  # (len(rows), message length) uint8


def _pattern(path: str) -> re.Pattern:
    return re.compile("^" + re.escape(path).replace(r"\[\*\]", r"\[(\d+)\]") + "$")


class TopicColumns:
    """All messages of one topic, in log-time order: `log_time_ns`, values by path."""

    def __init__(self, topic: str, type_name: str, log_time_ns: np.ndarray, groups: list[_Group]):
        self.topic = topic
        self.type_name = type_name
        self.log_time_ns = log_time_ns
        self.groups = groups

    def __len__(self) -> int:
        return len(self.log_time_ns)

    def _select(self, g: _Group, path: str) -> list[tuple[int, str, int]]:
        if "[*]" not in path:
            if path not in g.layout.leaves:
                raise KeyError(f"{self.topic}: no numeric field {path!r}")
            return [g.layout.leaves[path]]
        pat = _pattern(path)
        hits = sorted((tuple(int(x) for x in m.groups()), leaf) for p, leaf in g.layout.leaves.items()
                      if (m := pat.match(p)))
        return [leaf for _, leaf in hits]

    def array(self, path: str) -> np.ndarray:
        """Values at `path` for every message, as (n,) for a scalar, (n, k) for an array or a `[*]` path
        over a sequence of messages (float64 unless the field is another number type).  Raises
        ValueError if the count differs between messages (use `ragged`)."""
        parts = [self._group_array(g, path) for g in self.groups]
        shapes = {p.shape[1:] for p in parts}
        if len(shapes) > 1:
            raise ValueError(f"{self.topic}: {path} has different lengths in different messages ({sorted(shapes)})")
        shape = shapes.pop() if shapes else ()
        dtype = np.result_type(*[p.dtype for p in parts]) if parts else np.float64
        out = np.empty((len(self),) + shape, dtype)
        for g, p in zip(self.groups, parts):
            out[g.rows] = p
        return out

    def ragged(self, path: str) -> list[np.ndarray]:
        """Values at `path` per message, for fields whose length varies between messages."""
        out: list = [None] * len(self)
        for g in self.groups:
            vals = self._group_array(g, path)
            for r, v in zip(g.rows, vals):
                out[r] = v
        return out

    def _group_array(self, g: _Group, path: str) -> np.ndarray:
        leaves = self._select(g, path)
        star = "[*]" in path
        if not leaves:
            if star:
                return np.zeros((len(g.rows), 0))
            raise KeyError(f"{self.topic}: no numeric field {path!r}")
        dt = leaves[0][1]
        size = np.dtype(dt).itemsize
        if not star:
            off, dt, count = leaves[0]
            raw = np.ascontiguousarray(g.data[:, off:off + size * count])
            vals = raw.view(dt).reshape(len(g.rows), count)
            return vals if path in g.layout.arrays else vals[:, 0]
        offs = np.array([leaf[0] for leaf in leaves])
        idx = offs[:, None] + np.arange(size)[None, :]
        raw = np.ascontiguousarray(g.data[:, idx])  # (m, k, size)
        return raw.view(dt).reshape(len(g.rows), len(leaves))

    def strings(self, path: str) -> list:
        """Strings at `path` per message (a list of str per message for a `[*]` path)."""
        out: list = [None] * len(self)
        for g in self.groups:
            if "[*]" in path:
                pat = _pattern(path)
                hits = sorted((tuple(int(x) for x in m.groups()), v) for p, v in g.layout.strings.items()
                              if (m := pat.match(p)))
                spans = [v for _, v in hits]
            else:
                if path not in g.layout.strings:
                    raise KeyError(f"{self.topic}: no string field {path!r}")
                spans = [g.layout.strings[path]]
            cols = [[bytes(row[o:o + n]).decode("utf-8", "replace") for (o, n) in spans] for row in g.data]
            for r, c in zip(g.rows, cols):
                out[r] = c if "[*]" in path else c[0]
        return out

    def stamps_ns(self) -> np.ndarray:
        """header.stamp of every message as integer ns (the log time if the type has no header)."""
        g0 = self.groups[0].layout if self.groups else None
        if g0 is None or "header.stamp.sec" not in g0.leaves:
            return self.log_time_ns.copy()
        return self.array("header.stamp.sec").astype(np.int64) * 1_000_000_000 + \
            self.array("header.stamp.nanosec").astype(np.int64)


class _Builder:
    def __init__(self, topic: str, type_name: str, schema: str):
        self.topic = topic
        self.type_name = type_name
        self.types = parse_schema(type_name, schema)
        self.root = _short(type_name)
        self.times: list[int] = []
        self.data: list[bytes] = []

    def add(self, log_time_ns: int, data: bytes) -> None:
        self.times.append(log_time_ns)
        self.data.append(data)

    def build(self) -> TopicColumns:
        n = len(self.data)
        lengths = np.fromiter((len(d) for d in self.data), dtype=np.int64, count=n)
        remaining = np.arange(n)
        groups: list[_Group] = []
        while remaining.size:
            first = remaining[0]
            lay = layout(self.types, self.root, self.data[first])
            same_len = remaining[lengths[remaining] == lengths[first]]
            block = np.frombuffer(b"".join(self.data[i] for i in same_len), dtype=np.uint8).reshape(
                len(same_len), int(lengths[first]))
            ok = np.ones(len(same_len), bool)
            for off, v in lay.lengths:  # same length words in the same places = the same layout
                ok &= np.ascontiguousarray(block[:, off:off + 4]).view("<u4")[:, 0] == v
            groups.append(_Group(lay, same_len[ok], block[ok]))
            remaining = np.setdiff1d(remaining, same_len[ok], assume_unique=True)
        return TopicColumns(self.topic, self.type_name, np.asarray(self.times, dtype=np.int64), groups)


def read_columns(bag, topics: Iterable[str] | None = None) -> dict[str, TopicColumns]:
    """{topic: TopicColumns} of a bag folder or .mcap file (all topics, or those named)."""
    from .bag.reader import topic_schemas

    want = None if topics is None else set(topics)
    schemas = topic_schemas(bag)  # every file of a split bag; a cut file's from its records
    builders: dict[str, _Builder] = {}
    for m in read_messages(bag, topics=want):
        b = builders.get(m.topic)
        if b is None:
            if m.topic not in schemas:
                continue
            b = builders[m.topic] = _Builder(m.topic, *schemas[m.topic])
        b.add(m.log_time_ns, m.data)
    return {t: b.build() for t, b in builders.items()}
