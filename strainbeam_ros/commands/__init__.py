"""Sub-commands of `strainbeam` that live in their own modules (bag, replay, view, plot, ...).

Each module here defines
    add_parser(sub)   add its sub-parser(s) to the `strainbeam` sub-parsers
    run(args) -> int  do the work (exit code)
and raises CommandError for a failure the user can fix (one line, exit 2); cli.py finds
the modules, so adding a command does not touch cli.py.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil


class CommandError(Exception):
    """A bad input or an unusable file: printed as one line, exit code 2."""


def port_number(text: str) -> int:
    """argparse type of a TCP port (`launch --foxglove`, `replay --foxglove`): an integer 0-65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number (an integer 0-65535), got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port number (an integer 0-65535), got {port}")
    return port


def modules():
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            yield importlib.import_module(f"{__name__}.{info.name}")
