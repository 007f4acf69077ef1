"""Helpers of the sweep tests."""
from __future__ import annotations

import socket
from pathlib import Path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_spec(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def figures(rows):
    """The rows without what depends on where and how fast a point ran."""
    return [{k: v for k, v in r.items() if k not in ("wall_time_s", "cpu_time_s", "worker")} for r in rows]
