"""`strainbeam` command line: modal, static and transient solutions of a case file.

    strainbeam modes    CASE [--count K] [--about undeformed|deformed] [--json] [--set k=v ...]
    strainbeam modes    CASE --trim [--speed U] [--rigid] [--count K] [--json]   (free aircraft about trim)
    strainbeam static   CASE [--modes K] [--about ...] [--json] [--set k=v ...]
    strainbeam simulate CASE [--duration T] [--dt DT] [--modes K] [--about ...] [--out DIR]
                             [--json] [--set k=v ...]

CASE is a path to a case file or the bare name of one in config/cases/
(``strainbeam modes cantilever_1m``).  `--modes K` solves with the first K modes of
the kinds the case's `modal` settings name (0: the full finite-element model, even
if the case asks for modes); without it the case's `modal.count` decides.

Errors are one line on stderr, ``strainbeam: error: ...``, never a traceback.
Exit codes: 0 success, 2 usage/configuration/output errors, 3 solver errors
(no convergence), 1 an unexpected internal error, 130 interrupted (SIGINT), 143 `simulate --out`
stopped by SIGTERM (its steps so far written, as for SIGINT).
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense matrices: threads only add overhead

import argparse
import json
import signal
import sys
import time
import warnings
from pathlib import Path
from dataclasses import replace
from typing import Sequence

import numpy as np

from .commands import port_number

PROG = "strainbeam"
EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_CONFIG = 2
EXIT_SOLVER = 3
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM: simulate --out stopped by SIGTERM (its steps written, as for SIGINT)


class UsageError(Exception):
    """Bad command-line arguments (exit 2)."""


class OutputError(Exception):
    """Results could not be written (exit 2)."""


class Terminated(Exception):
    """simulate --out stopped by SIGTERM (exit 143); the message says where."""


class SimulationFailed(Exception):
    """A transient run stopped early (exit 3); the message has the step and residual."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + message
        raise UsageError(message)


def _positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (x > 0 and np.isfinite(x)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return x


def _nonnegative_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (x >= 0 and np.isfinite(x)):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return x


def _path(text: str) -> str:
    if not text.strip():  # '' would be the working directory
        raise argparse.ArgumentTypeError("expected a path, got an empty one")
    return text


def _count(minimum: int):
    def parse(text: str) -> int:
        try:
            k = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if k < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {k}")
        return k
    return parse


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Strain-based nonlinear beam (Su & Cesnik): modes, static and "
                                       "transient solutions of a YAML case.")
    sub = p.add_subparsers(dest="command", metavar="{modes,static,simulate,flutter,launch}")
    sub.required = True

    def common(sp):
        sp.add_argument("case", metavar="CASE", help="case file, or the name of one in config/cases/")
        sp.add_argument("--about", choices=("undeformed", "deformed"), default=None,
                        help="normal modes about the undeformed or the static deformed shape "
                             "(default: the case's modal.about)")
        sp.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
        sp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a case value before validation, e.g. structure.elements=10 or "
                             "loads.points.0.force=[0,0,10] (repeatable)")

    sp = sub.add_parser("modes", help="linear normal modes (ascending frequency); with --trim the roots of the "
                                      "free aircraft about level flight, flight-dynamic ones labelled")
    common(sp)
    sp.add_argument("--count", type=_count(1), default=10, help="number of modes to list (default 10)")
    sp.add_argument("--trim", action="store_true",
                    help="free aircraft: linearize about steady level flight (strainbeam trim) and list its "
                         "roots: phugoid, short period, Dutch roll, roll subsidence, spiral, heading, then the "
                         "--count least-damped aeroelastic ones (docs/trim.md)")
    sp.add_argument("--speed", type=_positive_float, default=None, metavar="U",
                    help="with --trim: flight speed, m/s (default: aero.speed)")
    sp.add_argument("--rigid", action="store_true",
                    help="with --trim: every stiffness times 1e4 (the rigid aircraft)")

    sp = sub.add_parser("static", help="nonlinear static solution under the case loads at t = 0")
    common(sp)
    sp.add_argument("--modes", type=_count(0), default=None, metavar="K",
                    help="modal solution with the first K modes of the case's kinds (0: full FEM)")

    sp = sub.add_parser("simulate", help="nonlinear transient solution")
    common(sp)
    sp.add_argument("--duration", type=_positive_float, default=None, metavar="T",
                    help="simulated time, s (default: transient.duration)")
    sp.add_argument("--dt", type=_positive_float, default=None, metavar="DT",
                    help="time step, s (default: transient.dt)")
    sp.add_argument("--modes", type=_count(0), default=None, metavar="K",
                    help="modal solution with the first K modes of the case's kinds (0: full FEM)")
    sp.add_argument("--out", type=_path, default=None, metavar="DIR",
                    help="write summary.json, timeseries.csv, result.npz and a bag of every topic the "
                         "nodes would publish (DIR/bag, rosbag2 MCAP) into DIR")
    sp.add_argument("--aero", choices=("node", "embedded"), default="node",
                    help="coupling of the inflow states: partitioned as with the aero node (default) or "
                         "monolithic; the bag then equals a lock-step launch with the same --aero")

    sp = sub.add_parser("flutter", help="flutter speed and frequency from a speed sweep of the linearized "
                                        "structure + inflow (needs an aero section)")
    common(sp)
    sp.add_argument("--speeds", type=_speeds, default=None, metavar="START:STOP:N",
                    help="speeds to sweep, m/s (default 0.5 U : 1.6 U : 23 for the case's U)")
    sp.add_argument("--modes", type=_count(0), default=None, metavar="K",
                    help="modal structure with the first K modes of the case's kinds (0: full FEM)")
    sub.add_parser("schema", help="print the JSON Schema of case files (docs/case_schema.json; for editors)")
    _add_launch(sub)
    from . import commands
    for mod in commands.modules():
        before = set(sub.choices)
        mod.add_parser(sub)
        for name in set(sub.choices) - before:
            EXTENSION_COMMANDS[name] = mod.run
    sub.metavar = "{" + ",".join(sub.choices) + "}"
    return p


EXTENSION_COMMANDS: dict = {}  # sub-command -> run(args), from strainbeam_ros/commands/


def _add_launch(sub):
    sp = sub.add_parser("launch", help="start the ROS 2 nodes of a case as processes (Ctrl-C stops them)")
    sp.add_argument("case", metavar="CASE")
    sp.add_argument("--pace", choices=("lockstep", "realtime", "fast"), default="fast")
    sp.add_argument("--rate", type=_positive_float, default=1.0, help="real-time factor for --pace realtime")
    sp.add_argument("--duration", type=_positive_float, default=None, metavar="T")
    sp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    sp.add_argument("--aero", choices=("node", "embedded"), default="node",
                    help="inflow states in the aero node's own process (default) or in the solver's")
    sp.add_argument("--controller", nargs="?", const="strain", default=None, choices=("strain", "attitude"),
                    help="also start an example controller (lock-step waits for its commands): strain (the default)"
                         " the strain-feedback flap controller, attitude the aircraft's pitch-attitude hold")
    sp.add_argument("--record", default=None, metavar="DIR", help="record every topic into a bag folder DIR")
    sp.add_argument("--viz", action="store_true", help="stream the run to a rerun viewer (live bridge)")
    sp.add_argument("--namespace", type=_namespace, default=None, metavar="NAME",
                    help="every node, topic and service of the run under /NAME (/clock, /diagnostics too): "
                         "runs on one ROS domain never mix")
    sp.add_argument("--network", action="store_true",
                    help="DDS on the normal network interfaces (default: loopback only, config/dds/loopback.xml)")
    sp.add_argument("--foxglove", nargs="?", type=port_number, const=8765, default=None, metavar="PORT",
                    help="serve every topic of the run to Foxglove on ws://127.0.0.1:PORT (default 8765)")
    sp.add_argument("--frame-names", choices=("world", "rep105"), default="world",
                    help="frame ids of G and B: world, body (default) or REP-105's odom, base_link")
    sp.add_argument("--realtime-priority", type=_fifo_priority, default=0, metavar="N",
                    help="with --pace realtime: run the solver and aero node under SCHED_FIFO priority N "
                         "(1-98; needs root or CAP_SYS_NICE), so that other jobs cannot delay a step")
    sp.add_argument("--progress", type=_nonnegative_float, default=None, metavar="S",
                    help="a progress line every S s of wall time (default: live on a terminal, every 10 s "
                         "otherwise; 0: none)")


def _fifo_priority(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        v = -1
    if not 1 <= v <= 98:
        raise argparse.ArgumentTypeError(f"expected a SCHED_FIFO priority from 1 to 98, got {text!r}")
    return v


def _namespace(text: str) -> str:
    import re

    name = text.strip("/")
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*", name) or "__" in name:
        raise argparse.ArgumentTypeError(f"expected a ROS namespace (letters, digits, _ and /, starting with a "
                                         f"letter), got {text!r}")
    return "/" + name


def _speeds(text: str):
    from .config import LIMIT_ENV, ConfigError, resource_limit

    parts = text.split(":")
    try:
        a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
    except (ValueError, IndexError):
        raise argparse.ArgumentTypeError(f"expected START:STOP:N, got {text!r}") from None
    if len(parts) != 3 or not (np.isfinite(a) and np.isfinite(b)) or not (0 < a < b) or n < 2:
        raise argparse.ArgumentTypeError(f"expected finite 0 < START < STOP and N >= 2, got {text!r}")
    try:
        limit = int(resource_limit("speeds"))
    except ConfigError as e:
        raise argparse.ArgumentTypeError(str(e)) from None
    if n > limit:  # each speed is an eigenvalue problem of the whole linearized system
        raise argparse.ArgumentTypeError(f"N = {n} speeds exceed the limit of {limit} "
                                         f"({LIMIT_ENV['speeds']}=N raises it)")
    return np.linspace(a, b, n)


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------

def _load(args):
    from .config import load_case, resolve_case_path

    path = resolve_case_path(args.case)
    case = load_case(path, args.overrides)
    args.context = f"{args.command} {case.name}"
    return path, case


def _system(case, args):
    """(system, modes, selected indices) for --modes / --about and the case's modal settings."""
    from .core.solvers import build_system

    from .core.solvers import SolverError

    if args.modes == 0:
        return build_system(case, settings=replace(case.modal, count=None, indices=()))
    try:
        return build_system(case, modes=args.modes, about=args.about)
    except SolverError as e:
        # more modes asked than the case has of its kinds: the option is wrong, the solver is not
        if args.modes is not None and str(e).startswith("the case has only"):
            raise UsageError(f"--modes {args.modes}: {e}") from None
        raise


def _solver_info(system, modes, idx) -> dict:
    info = {"solver": "FEM" if modes is None else "modal", "dof": int(system.nq + system.nu)}
    if modes is not None:
        idx = [int(i) for i in idx]
        info["modes"] = len(idx)
        info["mode_indices"] = [i + 1 for i in idx]
        info["mode_frequencies_hz"] = [float(modes.frequencies_hz[i]) for i in idx]
        info["mode_labels"] = [modes.labels[i] for i in idx]
    return info


def _solver_label(info: dict) -> str:
    if info["solver"] == "FEM":
        return f"FEM ({info['dof']} DOF)"
    n = info["modes"]
    return f"modal K={n} ({n} mode{'s' if n != 1 else ''}: #{', #'.join(map(str, info['mode_indices']))}; " \
           f"{info['dof']} DOF)"


def _jsonable(o):
    from .io.results import jsonable

    return jsonable(o)


def _print_json(obj) -> None:
    sys.stdout.write(json.dumps(_jsonable(obj), allow_nan=False) + "\n")
    sys.stdout.flush()


class _Progress:
    """A one-line progress bar on stderr, drawn only when stderr is a terminal."""

    def __init__(self, enabled: bool, label: str, width: int = 30):
        self.enabled = enabled and sys.stderr.isatty()
        self.label = label
        self.width = width
        self.t0 = time.perf_counter()
        self.last = -1.0
        self.drawn = False

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.1 and fraction < 1.0:
            return
        self.last = now
        f = min(max(float(fraction), 0.0), 1.0)
        n = int(round(f * self.width))
        el = now - self.t0
        eta = f" eta {el * (1 - f) / f:5.1f} s" if f > 0 else ""
        sys.stderr.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] {100 * f:5.1f}% "
                         f"{el:6.1f} s{eta}   ")
        sys.stderr.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            sys.stderr.write("\r" + " " * (len(self.label) + self.width + 40) + "\r")
            sys.stderr.flush()
            self.drawn = False


def _fmt3(v) -> str:
    return "[" + ", ".join(f"{x: .6g}" for x in v) + "]"


# --------------------------------------------------------------------------------------
# subcommands
# --------------------------------------------------------------------------------------

def cmd_modes(args) -> int:
    path, case = _load(args)  # a bad case is one line before the solvers (and numba) are imported
    from .core.solvers import modes_of

    if args.trim:
        return _flight_modes(path, case, args)
    if args.speed is not None or args.rigid:
        raise UsageError("--speed and --rigid apply to modes --trim only")
    about = args.about or case.modal.about
    m = modes_of(case, about=about, count=args.count)
    rows = [{"index": i + 1, "frequency_hz": float(f), "label": lab, "symmetry": sym}
            for i, (f, lab, sym) in enumerate(zip(m.frequencies_hz, m.labels, m.symmetry))]
    rigid = [float(f) for f in m.rigid_body_hz]
    if args.json:
        _print_json({"modes": rows, **({"rigid_body_hz": rigid} if rigid else {})})
        return EXIT_OK
    print(f"case {case.name}: {len(rows)} normal modes about the {about} shape "
          f"({case.structure.boundary}, {case.structure.n_strains} strain DOF)")
    if rigid:
        print(f"rigid-body roots [Hz]: {', '.join(f'{f:.3g}' for f in rigid)} (the six of a free structure)")
    print(f"{'#':>4}  {'frequency [Hz]':>15}  {'kind':<13} symmetry")
    for r in rows:
        print(f"{r['index']:>4}  {r['frequency_hz']:>15.6g}  {r['label']:<13} {r['symmetry']}")
    return EXIT_OK


def _flight_modes(path, case, args) -> int:
    """modes --trim: the roots of the free aircraft linearized about its trim (core.flight_dynamics)."""
    from .core import flight_dynamics as fd
    from .core.trim import TrimSetupError, trim

    if args.about is not None:
        raise UsageError("--about does not apply to modes --trim (the roots are about the trimmed flight)")
    try:
        res = trim(case, args.speed, rigid=args.rigid)
    except TrimSetupError as e:
        raise UsageError(f"{path}: {e}") from None
    model = fd.linearize_trim(case, res, rigid=args.rigid)
    rs = fd.roots(model)
    up = [r for r in rs if r.s.imag >= -1e-3]
    flight = [r for r in up if r.kind == "flight"]
    from .core.flutter import REPORT_BAND_HZ
    # the least damped below the flutter report's band (above it: extension and high modes, undamped)
    elastic = sorted((r for r in up if r.kind == "aeroelastic" and abs(r.s) < 2 * np.pi * REPORT_BAND_HZ),
                     key=lambda r: r.damping_ratio)[:args.count]
    n_inflow = sum(r.kind == "inflow" for r in up)
    out = {"case": case.name, "speed_m_s": res.speed, "rigid": bool(args.rigid), "pitch": res.pitch,
           "elevator": res.elevator, "thrust": res.thrust, "states": len(model.state_names),
           "flight_roots": [fd.root_dict(r) for r in flight],
           "aeroelastic_roots": [fd.root_dict(r) for r in elastic],
           "inflow_roots": n_inflow, "unstable_roots": sum(fd.root_dict(r)["unstable"] for r in up)}
    if args.json:
        _print_json(out)
        return EXIT_OK
    kind = "rigid" if args.rigid else "flexible"
    print(f"case {case.name} ({kind}): {len(model.state_names)} states linearized about level flight at "
          f"{res.speed:g} m/s (pitch {np.degrees(res.pitch):.4g} deg, elevator {np.degrees(res.elevator):.4g} deg, "
          f"thrust {res.thrust:.4g} N)")

    def row(r):
        flag = "  unstable" if fd.root_dict(r)["unstable"] else ""
        return (f"  {r.label:<22} {r.s.real:>11.5g} {r.s.imag:>+11.5g}j  {r.frequency_hz:>9.4g} Hz  "
                f"zeta {r.damping_ratio:>8.4g}{flag}")
    print("flight-dynamic roots [1/s]:")
    for r in flight:
        print(row(r))
    print(f"aeroelastic roots, the {len(elastic)} least damped below {REPORT_BAND_HZ:g} Hz:" if elastic else
          f"aeroelastic roots: none below {REPORT_BAND_HZ:g} Hz")
    for r in elastic:
        print(row(r))
    print(f"inflow roots: {n_inflow};  unstable roots: {out['unstable_roots']}")
    return EXIT_OK


def cmd_static(args) -> int:
    path, case = _load(args)
    from .core import structure as stc
    from .core.solvers import static

    system, modes, idx = _system(case, args)
    info = _solver_info(system, modes, idx)
    res = static(system, case.static)
    asm = system.asm
    tip = asm.tip_node(case.tip_member)
    p0 = stc.kinematics(asm, asm.eps0).p
    nodes = res.kin.p
    out = {
        "case": case.name,
        **info,
        "tip": {"position": nodes[tip], "displacement": nodes[tip] - p0[tip]},
        "nodes": nodes,
        "iterations": int(res.iterations),
        "residual": float(res.residual),
    }
    if args.json:
        _print_json(out)
        return EXIT_OK
    d = nodes[tip] - p0[tip]
    print(f"case:         {case.name}")
    print(f"solver:       {_solver_label(info)}")
    print(f"iterations:   {res.iterations} (relative residual {res.residual:.3e})")
    print(f"tip position: {_fmt3(nodes[tip])} m  (member {case.structure.members[case.tip_member].name!r})")
    print(f"tip displacement: {_fmt3(d)} m  (|d| = {np.linalg.norm(d):.6g} m)")
    return EXIT_OK


# simulate --out: what a bag chunk may span, so that a write error (disk full, `ulimit -f`) or a SIGKILL
# loses less than this much sim time of the bag: every chunk before the failing one is complete
OUT_CHUNK_DURATION_NS = 100_000_000
OUT_CHUNK_BYTES = 256 << 10


def _check_run_size(case, path, duration: float, dt: float, args) -> None:
    """Refuse a run beyond the step limit, or whose histories would not fit in memory, before it starts."""
    from .config import LIMIT_ENV, ConfigError, check_memory, resource_limit

    steps = duration / dt
    try:
        limit = int(resource_limit("steps"))
        if not steps <= limit:
            what = (f"--duration {duration:g} s" if args.duration is not None else
                    f"{path}: transient.duration {duration:g} s") + " / " + \
                   (f"--dt {dt:g} s" if args.dt is not None else f"transient.dt {dt:g} s")
            raise UsageError(f"{what} = {steps:.4g} time steps exceed the limit of {limit} "
                             f"({LIMIT_ENV['steps']}=N raises it)")
        outputs = steps / case.transient.output_every + 1
        elements = sum(m.elements for m in case.structure.members)
        nodes = elements + len(case.structure.members)
        # nodes and strains per output, the tip and body vectors, and numpy's per-array overhead
        per_output = 8 * (3 * nodes + 4 * elements + 20) + 1000
        check_memory(outputs * per_output, f"{int(round(steps))} steps of history", str(path), "--duration")
    except ConfigError as e:
        raise UsageError(str(e)) from None


class _NoBag(Exception):
    """Stands for io.bag.BagWriteError in a run that writes no bag (never raised)."""


def _stop_as_convergence(reason: str, cause: BaseException | None = None):
    """Why a recorded run stops before its end (SIGINT, a bag that cannot be written), as the one exception
    solvers.simulate answers with its partial result: the steps computed so far are kept."""
    from .core.integrators import ConvergenceError

    class Stopped(ConvergenceError):
        def __init__(self):
            RuntimeError.__init__(self, reason)
            self.cause = cause

    return Stopped()


class _OutFolder:
    """The --out folder of one run: the earlier run's files go before the new bag starts, the summary marks
    the state (running, then complete | interrupted | error) and is written last (docs/recording.md)."""

    STALE = ("summary.json", "timeseries.csv", "result.npz")

    def __init__(self, out: Path):
        self.out = out
        self.bag_dir = out / "bag"
        if out.exists() and not out.is_dir():
            raise OutputError(f"--out {out}: exists and is not a folder")
        if self.bag_dir.exists():
            names = {p.name for p in self.bag_dir.iterdir()} if self.bag_dir.is_dir() else None
            if names is None or not all(n == "metadata.yaml" or n.endswith(".mcap") for n in names):
                raise OutputError(f"--out {out}: {self.bag_dir} exists and is not a bag; not replacing it")

    def start(self, first_summary: dict) -> None:
        """Remove the earlier run (summary first, so no summary ever describes a bag it did not write; the
        bag folder by one rename), then mark this run as running."""
        import shutil

        from .io.results import write_summary_dict

        try:
            self.out.mkdir(parents=True, exist_ok=True)
            for name in self.STALE:
                try:
                    (self.out / name).unlink()
                except FileNotFoundError:
                    pass
            if self.bag_dir.exists():
                stale = self.out / f".bag.replaced-{os.getpid()}"
                os.replace(self.bag_dir, stale)
                shutil.rmtree(stale, ignore_errors=True)
            write_summary_dict(self.out, first_summary)
        except OSError as e:
            raise OutputError(f"cannot write to --out {self.out}: {e.strerror or e}") from None


def cmd_simulate(args) -> int:
    path, case = _load(args)
    from .core.solvers import TransientResult, simulate
    from .io.results import result_arrays, write_results

    if args.out is not None:
        from .io.bag import BagWriteError
    else:  # no bag is written: the bag library (and its readers) stays unimported
        BagWriteError = _NoBag

    if case.transient.initial == "trim":
        from .core.trim import TrimSetupError, flying_case
        try:
            case = flying_case(case)  # its elevator and engines at the trim's values
        except TrimSetupError as e:
            raise UsageError(f"{case.name}: transient.initial: trim: {e}") from None
    duration = case.transient.duration if args.duration is None else args.duration
    dt = case.transient.dt if args.dt is None else args.dt
    if dt > duration:
        raise UsageError(f"--dt {dt:g} s is longer than the duration {duration:g} s")
    _check_run_size(case, path, duration, dt, args)
    folder = _OutFolder(Path(args.out)) if args.out is not None else None
    system, modes, idx = _system(case, args)
    info = _solver_info(system, modes, idx)
    free = system.n_body > 0
    server = None
    aero_model = system.aero
    if case.aero is not None and args.aero == "node":
        from .core.aero import partitioned
        from .core.integrators import generalized_alpha as ga

        system, server = partitioned.in_process(system, ga.AlphaParams.of(case.transient))
    meta = {**info, "dt": dt, "duration": duration, "case_file": str(path),
            "overrides": list(args.overrides), "about": args.about or case.modal.about}
    bar = _Progress(not args.json, case.name)
    sink = None
    stop = {"signal": None, "bag_error": None}
    old_handlers = {}
    if folder is not None:
        # SIGINT or SIGTERM ends the run after the step in progress; its steps are kept and written
        def on_signal(signum, frame):
            if stop["signal"] is not None:  # a second one: stop now
                raise KeyboardInterrupt
            stop["signal"] = signum

        old_handlers = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        if folder is not None:
            from .ros.offline import BagSink

            folder.start({"case": case.name, "status": "running", "steps": 0, **meta})
            try:
                sink = BagSink(case, system, aero_model, server, folder.bag_dir, case_ref=str(path),
                               overrides=args.overrides, chunk_size=OUT_CHUNK_BYTES,
                               max_chunk_duration_ns=OUT_CHUNK_DURATION_NS)
            except BagWriteError as e:
                raise OutputError(str(e)) from None

            def on_step(state, step_info):
                # simulate has kept this state already: the bag gets it too, then the run may stop
                try:
                    sink.on_step(state, step_info)
                except BagWriteError as e:
                    stop["bag_error"] = str(e)
                    raise _stop_as_convergence(f"recording stopped the run at t = {state.t:.6g} s: {e}") from None
                # (not at the initial state: that call is outside simulate's loop, which keeps the partial result)
                if stop["signal"] is not None and step_info is not None:
                    how = "interrupted" if stop["signal"] == signal.SIGINT else "terminated (SIGTERM)"
                    raise _stop_as_convergence(f"{how} at t = {state.t:.6g} s")
        else:
            on_step = None
        try:
            res = simulate(case, system, duration, dt, progress=bar, on_step=on_step)
        except BagWriteError as e:  # pragma: no cover - on_step turns it into the partial result
            raise OutputError(f"recording stopped the run: {e}") from None
        except RuntimeError as e:
            if not hasattr(e, "cause"):
                raise
            # stopped at the very first state, before simulate's loop
            res = TransientResult(error=str(e))
    finally:
        bar.close()
        if sink is not None:
            try:
                sink.bag.close()
            except BagWriteError as e:
                stop["bag_error"] = stop["bag_error"] or str(e)
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)

    interrupted = stop["signal"] is not None and stop["bag_error"] is None and res.error is not None
    status = "interrupted" if interrupted else ("error" if res.error else "complete")
    meta["status"] = status
    write_error = None
    if args.out is not None:
        try:
            write_results(args.out, res, case, meta)
        except OSError as e:
            write_error = f"cannot write results to {args.out}: {e.strerror or e}"
            try:  # the summary alone says what happened (it is small: it fits where the arrays did not)
                from .io.results import summary, write_summary_dict

                write_summary_dict(args.out, summary(res, case, {**meta, "status": "error",
                                                                 "write_error": write_error}))
            except OSError:
                pass

    arr = result_arrays(res)
    if args.json:
        out = {
            "case": case.name,
            "status": status,
            "t": arr["t"],
            "tip_displacement": arr["tip_displacement"],
            "tip_velocity": arr["tip_velocity"],
            "steps": int(res.steps),
            "wall_time_s": float(res.wall_time_s),
            **info,
        }
        if free:
            out["body_velocity"] = arr["body_velocity"]
        from .io.results import invariants
        out.update(invariants(arr))  # momenta about G's origin, energies, works and their balance
        if res.error:
            out["error"] = res.error
        _print_json(out)
    else:
        t_end = float(arr["t"][-1]) if len(arr["t"]) else 0.0
        rtf = t_end / res.wall_time_s if res.wall_time_s > 0 else float("inf")
        disp = np.abs(arr["tip_displacement"])
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mx = np.nanmax(disp, axis=0) if len(disp) else np.full(3, np.nan)
        print(f"case:       {case.name}")
        print(f"solver:     {_solver_label(info)}")
        print(f"steps:      {res.steps} of {int(round(duration / dt))} (dt {dt:g} s, t = {t_end:g} s)")
        print(f"wall time:  {res.wall_time_s:.3f} s (real-time factor {rtf:.3g}: simulated s per wall s)")
        print(f"max |tip displacement| [m]: x {mx[0]:.6g}  y {mx[1]:.6g}  z {mx[2]:.6g}")
        if args.out is not None and write_error is None:
            print(f"results:    {args.out} ({status})")
    sys.stdout.flush()
    if res.error:
        msg = f"simulate {case.name}: {res.error}"
        if args.out is not None:
            msg += (f"; partial results written to {args.out}" if write_error is None
                    else f"; and {write_error}")
        if interrupted:
            raise KeyboardInterrupt(msg) if stop["signal"] == signal.SIGINT else Terminated(msg)
        if stop["bag_error"] is not None:
            raise OutputError(msg)
        raise SimulationFailed(msg)
    if stop["bag_error"] is not None:  # the run ended, but the bag could not be finalized
        raise OutputError(f"simulate {case.name}: {stop['bag_error']}")
    if write_error is not None:
        raise OutputError(write_error)
    return EXIT_OK


def cmd_flutter(args) -> int:
    path, case = _load(args)
    from .core import flutter

    if case.aero is None:
        raise UsageError(f"{path}: aero: the case has no aero section; flutter needs aerodynamics")
    if case.structure.boundary != "clamped":
        raise UsageError(f"{path}: structure.boundary: flutter sweeps clamped structures; a free aircraft's "
                         f"roots about trim: strainbeam modes {case.name} --trim")
    about = args.about or "undeformed"
    speeds = args.speeds if args.speeds is not None else np.linspace(0.5, 1.6, 23) * case.aero.speed

    def build(c):
        return _system(c, argparse.Namespace(modes=args.modes, about=args.about))

    res = flutter.sweep(case, speeds, about=about, build=build)
    out = {"case": case.name, "about": about, **flutter.report(res)}
    if args.json:
        _print_json(out)
        return EXIT_OK
    print(f"case:      {case.name} (linearized about the {about} shape, "
          f"{len(speeds)} speeds {speeds[0]:g} to {speeds[-1]:g} m/s)")
    if res.unstable_at_start:
        print(f"unstable at the first speed ({speeds[0]:g} m/s): "
              + ", ".join(f"{lab or 'root'} ({abs(z.imag) / (2 * np.pi):.4g} Hz, Re s {z.real:.3g} 1/s)"
                          for z, lab in res.unstable_at_start))
    fs = "none in the sweep" if res.flutter_speed is None else \
        f"{res.flutter_speed:.4g} m/s at {res.flutter_frequency_hz:.4g} Hz ({res.flutter_mode})"
    dv = "none in the sweep" if res.divergence_speed is None else f"{res.divergence_speed:.4g} m/s ({res.divergence_mode})"
    print(f"flutter:   {fs}")
    print(f"divergence: {dv}")
    for c in res.crossings:
        what = "unstable" if c.destabilizing else "stable again"
        freq = f" at {c.frequency_hz:.4g} Hz" if c.kind == "flutter" else ""
        print(f"  crossing: {c.kind:10s} {c.speed:8.4g} m/s{freq}, {c.mode} ({what} above)")
    n_above = sum(int(np.count_nonzero(np.abs(r.eigenvalues[r.eigenvalues.imag >= 0]) >= 2 * np.pi * flutter.REPORT_BAND_HZ))
                  for r in res.sweep)
    print(f"roots above {flutter.REPORT_BAND_HZ:g} Hz: {n_above} over the sweep, searched like the rest "
          f"(listed in --json)")
    return EXIT_OK


def cmd_launch(args) -> int:
    if args.realtime_priority and args.pace != "realtime":
        return _error(f"launch: --realtime-priority applies to --pace realtime only (got --pace {args.pace})", EXIT_CONFIG)
    path, case = _load(args)  # validate the case (one clear line) before starting any process
    from .ros import launcher

    code = launcher.launch(str(path), pace=args.pace, duration=args.duration or 0.0, overrides=args.overrides,
                           rate=args.rate, aero=args.aero, controller=args.controller, record=args.record,
                           viz=args.viz, namespace=args.namespace, network=args.network, foxglove=args.foxglove,
                           progress_every=args.progress, frame_names=args.frame_names,
                           realtime_priority=args.realtime_priority)
    if launcher.left_open():  # interpreter teardown would wait on the participant that did not close
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def cmd_schema(args) -> int:
    from .config import json_schema_text

    sys.stdout.write(json_schema_text())
    return EXIT_OK


COMMANDS = {"modes": cmd_modes, "static": cmd_static, "simulate": cmd_simulate, "flutter": cmd_flutter,
            "launch": cmd_launch, "schema": cmd_schema}


def _error(msg: str, code: int) -> int:
    sys.stderr.write(f"{PROG}: error: {' '.join(str(msg).split())}\n")
    sys.stderr.flush()
    return code


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if hasattr(signal, "SIGXFSZ"):  # over `ulimit -f` a write fails with EFBIG (one line), not a core dump
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        args = build_parser().parse_args(argv)
    except UsageError as e:
        return _error(str(e), EXIT_CONFIG)
    except SystemExit as e:  # --help
        return int(e.code or 0) if not isinstance(e.code, str) else _error(e.code, EXIT_CONFIG)

    from .commands import CommandError
    from .config import ConfigError
    from .core.errors import ConvergenceError, SolverError  # without the solvers: an input error stays quick

    try:
        with warnings.catch_warnings():
            if not sys.warnoptions:  # numerical warnings of a diverging run would break the one-line rule
                warnings.simplefilter("ignore", RuntimeWarning)
            return (COMMANDS.get(args.command) or EXTENSION_COMMANDS[args.command])(args)
    except CommandError as e:
        return _error(str(e), EXIT_CONFIG)
    except ConfigError as e:
        return _error(str(e), EXIT_CONFIG)
    except (UsageError, OutputError) as e:
        return _error(str(e), EXIT_CONFIG)
    except SimulationFailed as e:
        return _error(str(e), EXIT_SOLVER)
    except (SolverError, ConvergenceError) as e:
        return _error(f"{getattr(args, 'context', args.command)}: {e}", EXIT_SOLVER)
    except (np.linalg.LinAlgError, ArithmeticError) as e:
        return _error(f"{getattr(args, 'context', args.command)}: solver failed: {type(e).__name__}: {e}",
                      EXIT_SOLVER)
    except KeyboardInterrupt as e:
        return _error(str(e) or "interrupted", EXIT_INTERRUPTED)
    except Terminated as e:
        return _error(str(e), EXIT_TERMINATED)
    except BrokenPipeError:
        return EXIT_OK
    except Exception as e:  # never a traceback
        return _error(f"internal error: {type(e).__name__}: {e}", EXIT_INTERNAL)


if __name__ == "__main__":
    sys.exit(main())
