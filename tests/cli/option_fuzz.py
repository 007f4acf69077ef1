"""Bad values for every option of every `strainbeam` sub-command, run in-process through `cli.main`.

The options are read from the parser itself, so a new option is tried without editing this file.
Each trial replaces one option of a quick, valid command line with one bad value (NaN, inf,
negative, zero, huge, empty, not a number, unwritable or special paths) and records the exit code
and stderr.  A trial is *broken* when stderr holds a traceback or an `internal error`, or when the
exit code is 1 (the code of an unexpected internal error).

    .venv/bin/python tests/cli/option_fuzz.py     # prints the counts and every broken trial

Sub-commands that start processes or servers (launch, replay, sweep) are tried only where argparse
itself rejects the value: a value it accepts would start the graph.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import tempfile
from pathlib import Path

NUMBERS = ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "", "x", "1e-320"]
PATHS = ["", "/proc/strainbeam/x", "/proc/x.rrd", "/dev/zero", "/etc/shadow", "/etc/hostname/x"]
SPEEDS = ["1:inf:3", "nan:2:3", "1:2:1e9", "1:2:100000", "2:1:3", "1:2", "-1:2:3", "1:2:3:4", ""]
SETS = ["structure.elements=10000", "structure.elements=nan", "transient.dt=1e-12", "transient.dt=-1",
        "=", "x", "structure.members.99.length=1", "aero.speed=inf", "name=", "loads.points.0.force=[nan,0,0]"]
PARSE_ONLY = {"launch", "replay", "sweep"}


def _bad_values(action: argparse.Action) -> list[str]:
    name = (action.option_strings or [action.dest])[-1]
    if action.choices is not None and not isinstance(action.choices, dict):
        return ["", "garbage", "NaN"]
    if name == "--speeds":
        return SPEEDS
    if name == "--set":
        return SETS
    if name in ("--out", "--save", "--record") or action.dest in ("case", "bag"):
        return PATHS + (["/tmp"] if action.dest in ("case", "bag") else [])
    return NUMBERS


def trials(parser: argparse.ArgumentParser, bases: dict[str, list[str]]):
    """(command, argv) pairs: each base command line with one option (or positional) replaced by a bad value."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for cmd, sp in sub.choices.items():
        nested = [a for a in sp._actions if isinstance(a, argparse._SubParsersAction)]
        pairs = [(f"{cmd} {n}", p, [cmd, n]) for n, p in nested[0].choices.items()] if nested else [(cmd, sp, [cmd])]
        for label, p, head in pairs:
            base = bases.get(label)
            if base is None:
                continue
            for action in p._actions:
                if isinstance(action, (argparse._HelpAction, argparse._StoreTrueAction, argparse._StoreFalseAction,
                                       argparse._SubParsersAction)) or action.nargs == 0:
                    continue
                for value in _bad_values(action):
                    if action.option_strings:
                        opt = action.option_strings[-1]
                        argv = head + _without(base, opt) + [opt, value]
                    else:  # the positional: the first item of the base
                        argv = head + [value] + base[1:]
                    yield label, argv


def _without(base: list[str], opt: str) -> list[str]:
    out, skip = [], False
    for i, a in enumerate(base):
        if skip:
            skip = False
            continue
        if a == opt:
            skip = True
            continue
        out.append(a)
    return out


class Hang(BaseException):
    """A trial over TRIAL_TIMEOUT seconds (the script's own runs of older versions; main() lets it through)."""


HANG = -2
TRIAL_TIMEOUT = float(os.environ.get("FUZZ_TRIAL_TIMEOUT", "0"))


def _alarm(signum, frame):
    raise Hang()


def run_one(argv: list[str], parse_only: bool) -> tuple[int, str]:
    if TRIAL_TIMEOUT > 0:
        import signal

        signal.signal(signal.SIGALRM, _alarm)
        signal.setitimer(signal.ITIMER_REAL, TRIAL_TIMEOUT)
        try:
            return _run_one(argv, parse_only)
        except Hang:
            return HANG, "hang\n"
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
    return _run_one(argv, parse_only)


def _run_one(argv: list[str], parse_only: bool) -> tuple[int, str]:
    from strainbeam_ros import cli

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        if parse_only:
            try:
                cli.build_parser().parse_args(argv)
                return -1, ""  # accepted: would start processes, not run here
            except cli.UsageError as e:
                return cli.EXIT_CONFIG, f"strainbeam: error: {e}\n"
            except SystemExit as e:
                return int(e.code or 0), err.getvalue()
            except Exception as e:  # what main() would print as an internal error
                import traceback

                traceback.print_exc()
                return cli.EXIT_INTERNAL, err.getvalue()
        try:
            code = cli.main(argv)
        except Hang:
            raise
        except BaseException as e:  # a traceback main() let through
            import traceback

            traceback.print_exc()
            code = getattr(e, "code", cli.EXIT_INTERNAL) if isinstance(e, SystemExit) else cli.EXIT_INTERNAL
    return code, err.getvalue()


def broken(code: int, stderr: str) -> bool:
    return code in (1, HANG) or "Traceback" in stderr or "internal error" in stderr


def bases(bag: Path, work: Path) -> dict[str, list[str]]:
    """Quick valid command lines (bag: a small simulate --out bag folder; work: a scratch folder)."""
    return {
        "modes": ["cantilever_1m", "--count", "3"],
        "static": ["cantilever_1m", "--modes", "4"],
        "simulate": ["cantilever_1m", "--duration", "0.003", "--dt", "0.001", "--out", str(work / "sim")],
        "flutter": ["hale_wing_aero", "--speeds", "20:30:2", "--modes", "8"],
        "bag info": [str(bag)],
        "bag repair": [str(bag), "--out", str(work / "repaired")],
        "plot": [str(bag), "--out", str(work / "plots"), "--modes", "2"],
        "view": [str(bag), "--save", str(work / "v.rrd")],
        "launch": ["cantilever_1m", "--duration", "0.01"],
        "replay": [str(bag)],
        "sweep": [],
    }


def make_bag(work: Path) -> Path:
    from strainbeam_ros import cli

    with contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["simulate", "cantilever_1m", "--duration", "0.01", "--out", str(work / "run")])
    assert code == 0
    return work / "run" / "bag"


def fuzz(work: Path):
    """[(command, argv, code, stderr)] of every trial."""
    from strainbeam_ros import cli

    here = os.getcwd()
    os.chdir(work)  # what a bad value writes "here" lands in the scratch folder
    try:
        bag = make_bag(work)
        results = []
        for label, argv in trials(cli.build_parser(), bases(bag, work)):
            cmd = label.split()[0]
            code, stderr = run_one(argv, cmd in PARSE_ONLY)
            results.append((label, argv, code, stderr))
        return results
    finally:
        os.chdir(here)


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    with tempfile.TemporaryDirectory() as d:
        res = fuzz(Path(d))
        bad = [r for r in res if broken(r[2], r[3])]
        ran = sum(1 for r in res if r[2] != -1)
        hangs = sum(1 for r in res if r[2] == HANG)
        print(f"{len(res)} trials ({ran} run, {len(res) - ran} accepted by the parser of a command that starts "
              f"processes, not run); {len(bad)} broken (traceback / internal error / exit 1 / over "
              f"{TRIAL_TIMEOUT:g} s: {hangs})")
        for label, argv, code, stderr in bad:
            last = stderr.strip().splitlines()[-1] if stderr.strip() else ""
            print(f"  exit {code}: strainbeam {' '.join(argv)!s}\n      {last[:200]}")
        sys.exit(0)
