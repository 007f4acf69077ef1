"""`strainbeam bag info BAG [--json]` and `strainbeam bag repair BAG [--out DIR]`.

info: topics, types, counts, offered QoS, sim-time span; for a file that was not finalized (killed
recorder, full disk) what is readable and where it stops.  repair: rewrite what is readable into a
new finalized bag folder (default BAG_repaired), leaving BAG untouched.
"""
from __future__ import annotations

import json
import sys

from . import CommandError


def add_parser(sub) -> None:
    sp = sub.add_parser("bag", help="inspect or repair a recorded bag (rosbag2 MCAP folder or .mcap file)")
    bag_sub = sp.add_subparsers(dest="bag_command", metavar="{info,repair}")
    bag_sub.required = True
    p = bag_sub.add_parser("info", help="topics, counts, times; what is readable of a truncated file")
    p.add_argument("bag", metavar="BAG", help="bag folder or .mcap file")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p = bag_sub.add_parser("repair", help="rewrite what is readable of a truncated bag as a finalized bag")
    p.add_argument("bag", metavar="BAG", help="bag folder or .mcap file")
    p.add_argument("--out", default=None, metavar="DIR", help="new bag folder (default: BAG_repaired next to BAG)")
    p.add_argument("--json", action="store_true", help="print the repaired bag's summary as JSON")


def seconds(ns: int | None) -> str:
    """Integer nanoseconds as seconds with all nine digits, without going through a float."""
    if ns is None:
        return "-"
    ns = int(ns)
    sign, ns = ("-", -ns) if ns < 0 else ("", ns)
    return f"{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d} s"


_seconds = seconds


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return ""


def format_info(info) -> str:
    """ros2-bag-info-like text of a BagInfo."""
    files = info.files or [info.path]
    lines = [f"File:          {files[0]}"] if len(files) == 1 else \
        [f"Files:         {len(files)} (split bag, read in this order)"] + [f"               {f}" for f in files]
    for m in info.missing_files:
        lines.append(f"Missing:       {m} (listed in metadata.yaml, not in the folder: its messages are not counted)")
    lines += [f"Size:          {_size(info.file_size)}",
             f"Storage:       mcap (profile {info.profile or '?'}, chunks {info.chunk_count}"
             f"{', ' + info.compression if info.compression else ''})"]
    if info.finalized:
        lines.append("Finalized:     yes" + ("" if info.metadata_yaml or info.folder is None else
                                             " (no metadata.yaml in the folder)"))
    else:
        pct = 100.0 * info.readable_bytes / info.file_size if info.file_size else 0.0
        lines.append(f"Finalized:     NO - readable up to byte {info.readable_bytes} of {info.file_size} "
                     f"({pct:.1f} %); {info.stop_reason}")
        lines.append(f"               readable messages end at log time {_seconds(info.end_ns)}; "
                     f"`strainbeam bag repair` writes them into a finalized bag")
    lines += [f"Messages:      {info.message_count}",
              f"Start:         {_seconds(info.start_ns)}",
              f"End:           {_seconds(info.end_ns)}",
              f"Duration:      {_seconds(info.duration_ns if info.start_ns is not None else None)}",
              "Topics:"]
    width = max((len(t.topic) for t in info.topics), default=0)
    for t in info.topics:
        rel = next((ln.split(":", 1)[1].strip() for ln in t.offered_qos_profiles.splitlines()
                    if ln.strip().startswith("reliability:")), "?")
        dur = next((ln.split(":", 1)[1].strip() for ln in t.offered_qos_profiles.splitlines()
                    if ln.strip().startswith("durability:")), "?")
        lines.append(f"  {t.topic:<{width}}  {t.type_name}  count {t.message_count}  qos {rel}/{dur}")
    return "\n".join(lines)


def run(args) -> int:
    from ..io import bag

    try:
        src = bag.bag_info(args.bag)
        out = bag.repair(args.bag, args.out) if args.bag_command == "repair" else None
    except (bag.BagReadError, bag.BagWriteError) as e:
        raise CommandError(str(e)) from None
    except OSError as e:
        raise CommandError(f"{args.bag}: {e.strerror or e}") from None
    if src.missing_files:
        print(f"strainbeam: warning: {bag.missing_files_message(args.bag, src.missing_files)}", file=sys.stderr,
              flush=True)
    if out is None:
        print(json.dumps(src.to_dict(), indent=2) if args.json else format_info(src))
        return 0
    if args.json:
        print(json.dumps({"source": src.to_dict(), "repaired": out.to_dict()}, indent=2))
        return 0
    where = ("the source was finalized: copied whole" if src.finalized else
             f"the source stops at byte {src.readable_bytes} of {src.file_size}: {src.stop_reason}")
    print(f"repaired {args.bag} -> {out.folder}: {out.message_count} messages, log time "
          f"{_seconds(out.start_ns)} .. {_seconds(out.end_ns)}; {where}")
    print(format_info(out))
    return 0
