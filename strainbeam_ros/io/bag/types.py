"""Message types from the installed interface files (share/<pkg>/msg/*.msg, *.json), without rclpy.

What a rosbag2 writer needs of a type: the ros2msg schema text (root .msg text and every dependency,
as rosbag2's local message-definition source builds it), the RIHS01 type hash, and whether a
message starts with a stamp (so the recorder can read sim time from the raw CDR bytes).
"""
from __future__ import annotations

import functools
import json
import os
import re
import struct
import sys
from pathlib import Path

PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                        "int32", "uint32", "int64", "uint64", "string", "wstring"})
SEPARATOR = "=" * 80
_FIELD = re.compile(r"^\s*([A-Za-z][\w/]*(?:<=\d+)?(?:\[[^\]]*\])?)\s+([A-Za-z]\w*)\s*(=)?")
STAMP_TYPES = frozenset({"std_msgs/Header", "builtin_interfaces/Time"})


class UnknownTypeError(LookupError):
    """No .msg file of this type in any installed share directory."""


def split_type(type_name: str) -> tuple[str, str]:
    """'pkg/msg/Type' or 'pkg/Type' -> ('pkg', 'Type')."""
    parts = type_name.strip("/").split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise UnknownTypeError(f"not a message type name: {type_name!r} (expected pkg/msg/Type)")


def full_name(type_name: str) -> str:
    pkg, name = split_type(type_name)
    return f"{pkg}/msg/{name}"


def share_dirs() -> list[Path]:
    """Install prefixes' share/ folders: AMENT_PREFIX_PATH entries first, then the running venv."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix, sys.base_prefix]
    seen, out = set(), []
    for p in prefixes:
        d = Path(p) / "share"
        if d not in seen and d.is_dir():
            seen.add(d)
            out.append(d)
    return out


@functools.lru_cache(maxsize=None)
def _msg_file(pkg: str, name: str, suffix: str) -> Path:
    for share in share_dirs():
        f = share / pkg / "msg" / f"{name}{suffix}"
        if f.is_file():
            return f
    raise UnknownTypeError(f"type {pkg}/msg/{name} is not installed (no share/{pkg}/msg/{name}{suffix} under "
                           f"{', '.join(str(s) for s in share_dirs()) or 'any prefix'})")


@functools.lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    pkg, name = split_type(type_name)
    return _msg_file(pkg, name, ".msg").read_text()


def _resolve(token: str, package: str) -> str | None:
    """A field's type token -> 'pkg/Type' (None for primitives). Strips array and bound suffixes."""
    base = token.split("[", 1)[0].split("<=", 1)[0]
    if base in PRIMITIVES:
        return None
    if base in ("time", "duration"):  # ROS 1 spellings that rosidl still maps
        return f"builtin_interfaces/{base.capitalize()}"
    if "/" in base:
        pkg, name = split_type(base)
        return f"{pkg}/{name}"
    if base == "Header":  # rosidl resolves a bare Header to std_msgs/Header
        return "std_msgs/Header"
    return f"{package}/{base}"


def fields(type_name: str) -> list[tuple[str, str, bool]]:
    """(type token, field name, is_array) of each field, constants left out, in file order."""
    out = []
    for line in msg_text(type_name).splitlines():
        m = _FIELD.match(line)
        if m and not m.group(3):  # group 3: '=' of a constant
            out.append((m.group(1), m.group(2), "[" in m.group(1)))
    return out


def dependencies(type_name: str) -> list[str]:
    """Direct non-primitive dependencies as 'pkg/Type', sorted (rosbag2 keeps them in a std::set)."""
    pkg, _ = split_type(type_name)
    deps = {d for token, _, _ in fields(type_name) if (d := _resolve(token, pkg))}
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def schema_text(type_name: str) -> str:
    """The ros2msg schema as rosbag2 writes it: root text, then each dependency depth-first, once."""
    seen: set[str] = set()

    def append(t: str) -> str:
        text = msg_text(t)
        for dep in dependencies(t):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep)
        return text

    return append(type_name)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash from share/<pkg>/msg/<Type>.json ('' if the file has none)."""
    pkg, name = split_type(type_name)
    try:
        doc = json.loads(_msg_file(pkg, name, ".json").read_text())
    except UnknownTypeError:
        return ""
    want = f"{pkg}/msg/{name}"
    return next((h["hash_string"] for h in doc.get("type_hashes", []) if h.get("type_name") == want), "")


@functools.lru_cache(maxsize=None)
def has_leading_stamp(type_name: str) -> bool:
    """True when the serialized message begins with builtin_interfaces/Time: the type is Time or Header,
    or its first field is (recursively) a Header or a Time, not in an array."""
    pkg, name = split_type(type_name)
    if f"{pkg}/{name}" in STAMP_TYPES:
        return True
    f = fields(type_name)
    if not f:
        return False
    token, _, is_array = f[0]
    dep = _resolve(token, pkg)
    if dep is None or is_array:
        return False
    return dep in STAMP_TYPES or has_leading_stamp(dep)


def stamp_offset(type_name: str) -> int | None:
    """Where a message's own stamp sits in its CDR body: 0 when it leads (has_leading_stamp); 4 when the
    first field is an unbounded sequence of stamped messages (tf2_msgs/TFMessage: the first transform's
    header, after the sequence's uint32 length); None when it has none."""
    if has_leading_stamp(type_name):
        return 0
    pkg, _ = split_type(type_name)
    f = fields(type_name)
    if not f:
        return None
    token, _, _ = f[0]
    if not token.endswith("[]"):
        return None
    dep = _resolve(token, pkg)
    return 4 if dep is not None and has_leading_stamp(dep) else None


def leading_stamp_ns(data: bytes | memoryview, offset: int = 0) -> int | None:
    """sec/nanosec of a builtin_interfaces/Time at `offset` of the CDR body (stamp_offset), as ns; None if
    unreadable (or, at offset 4, when the sequence is empty).

    The 4-byte encapsulation header says the byte order (0x0000/0x0006 big, 0x0001/0x0007 little
    endian: plain CDR and XCDR2); the stamp is the first 8 bytes of the body (int32 sec, uint32 nanosec)."""
    if len(data) < 12 + offset or data[0] != 0 or data[1] not in (0, 1, 6, 7):
        return None
    order = "<" if data[1] & 1 else ">"
    if offset and struct.unpack_from(order + "I", data, 4)[0] == 0:
        return None
    sec, nsec = struct.unpack_from(order + "iI", data, 4 + offset)
    if sec < 0 or nsec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nsec
