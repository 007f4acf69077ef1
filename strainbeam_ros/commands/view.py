"""`strainbeam view BAG`: a recorded run in rerun (3-D beam coloured by strain, gauges, loads, plots).

    strainbeam view BAG [--save FILE.rrd] [--web [--web-port P] [--grpc-port G]] [--viewer-port P]
                        [--case CASE [--set K=V ...]] [--strain eps_x|kappa_x|kappa_y|kappa_z]

BAG is a bag folder, a .mcap file, or the folder `strainbeam simulate --out DIR` writes (DIR/bag).
Without --save or --web it streams to the native viewer (the one on --viewer-port, or a new one:
needs a display).  --save only writes the .rrd; --web serves the web viewer on 127.0.0.1 until
Ctrl-C (the file is --save's, or a temporary one).  The case (for gauges, wing outline, flaps,
the undeformed tip) is --case, or the bag's custom data `case`; without one the view shows what
the messages hold.
"""
from __future__ import annotations

import os
import signal
import sys
import tempfile
import time
import warnings
from pathlib import Path

from . import CommandError

STRAINS = ("eps_x", "kappa_x", "kappa_y", "kappa_z")


def _port(text: str) -> int:
    import argparse

    try:
        p = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 < p < 65536:
        raise argparse.ArgumentTypeError(f"port must be 1-65535, got {p}")
    return p


def add_parser(sub) -> None:
    sp = sub.add_parser("view", help="look at a recorded run in rerun (3-D beam coloured by strain, plots)")
    sp.add_argument("bag", metavar="BAG", help="bag folder (metadata.yaml + .mcap) or a .mcap file")
    sp.add_argument("--save", metavar="FILE.rrd", default=None, help="write the rerun recording to FILE.rrd "
                                                                     "(and open no viewer, unless --web)")
    sp.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 until Ctrl-C")
    sp.add_argument("--web-port", type=_port, default=9090, metavar="P", help="web viewer HTTP port (default 9090)")
    sp.add_argument("--grpc-port", type=_port, default=9877, metavar="G",
                    help="rerun gRPC port of the web viewer's data (default 9877)")
    sp.add_argument("--viewer-port", type=_port, default=9876, metavar="P",
                    help="gRPC port of the native viewer: the one listening there, or a new one (default 9876)")
    sp.add_argument("--case", default=None, metavar="CASE", help="the run's case (default: the bag's custom data)")
    sp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a value of --case (repeatable)")
    sp.add_argument("--strain", choices=STRAINS, default="kappa_y",
                    help="strain that colours the beam (default kappa_y, flat bending curvature)")


def load(args):
    """The bag as a BeamRun, or a one-line CommandError."""
    from mcap.exceptions import McapError

    from ..io import beam_run as br
    from ..io.bag import BagReadError, MissingBagFileWarning, bag_files, missing_files_message
    from ..io.bag_arrays import CdrError

    if args.overrides and not args.case:
        raise CommandError(f"{args.command}: --set needs --case")
    bag = Path(args.bag)
    if not str(args.bag).strip() or not bag.exists():
        raise CommandError(f"{args.command}: no bag at {args.bag}")
    if bag.is_dir() and not any(bag.glob("*.mcap")) and (bag / "bag").is_dir():
        bag = bag / "bag"  # the output folder of `strainbeam simulate --out DIR`
    try:
        _, missing = bag_files(bag)
        if missing:  # a split bag with a file gone: say so once, show the rest
            print(f"strainbeam: warning: {missing_files_message(args.bag, missing)}", file=sys.stderr, flush=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", MissingBagFileWarning)
            return br.load_run(bag, case=args.case, overrides=args.overrides)
    except (BagReadError, br.RunError, CdrError, McapError) as e:
        raise CommandError(f"{args.command}: {args.bag}: {e}") from None
    except OSError as e:
        raise CommandError(f"{args.command}: {args.bag}: {e.strerror or e}") from None


def run(args) -> int:
    from ..io import rerun_view as rv

    if args.save is not None and not str(args.save).endswith(".rrd"):
        raise CommandError(f"view: --save {args.save}: the file name must end in .rrd")
    if args.save is None and not args.web and not rv.has_display():
        raise CommandError("view: no display for the native viewer (DISPLAY/WAYLAND_DISPLAY unset): "
                           "use --save FILE.rrd or --web")
    if args.save is not None:
        _check_writable(Path(args.save))
    t0 = time.perf_counter()
    run_ = load(args)
    span = f"{len(run_.t)} samples, t = {run_.t[0]:g}..{run_.t[-1]:g} s"
    if args.save is None and not args.web:
        return _spawn(run_, args, span, t0)
    tmp = None
    path = Path(args.save) if args.save else None
    if path is None:
        tmp = tempfile.TemporaryDirectory(prefix="strainbeam_view_")
        path = Path(tmp.name) / "run.rrd"
    try:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            rv.save_rrd(run_, path, strain=args.strain)
        except OSError as e:
            raise CommandError(f"view: cannot write {path}: {e.strerror or e}") from None
        except RuntimeError as e:  # rerun's file sink reports a failed create or write as RuntimeError
            raise CommandError(f"view: cannot write {path}: {' '.join(str(e).split())}") from None
        if not path.is_file():
            raise CommandError(f"view: cannot write {path}")
        print(f"view: {args.bag}: {span} -> {path} in {time.perf_counter() - t0:.1f} s", flush=True)
        if args.web:
            return _serve_web(path, args)
        return 0
    finally:
        if tmp is not None:
            tmp.cleanup()


def _check_writable(path: Path) -> None:
    """Refuse an unwritable --save target before the bag is read (seconds) and rerun fails on it."""
    if path.is_dir():
        raise CommandError(f"view: --save {path}: is a directory")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise CommandError(f"view: --save {path}: cannot write there: {e.strerror or type(e).__name__}") from None


def _spawn(run_, args, span, t0) -> int:
    """Stream the run to the native viewer on --viewer-port: the one running there, or a new one."""
    import rerun as rr

    from ..io import rerun_view as rv

    port = args.viewer_port
    if not rv.port_open(port):
        try:
            rv.start_viewer(["--port", port, "--expect-data-soon"], port, outlive=True)  # the user's window
        except rv.ViewerError as e:
            raise CommandError(f"view: {e}") from None
    sc = rv.Scene.from_run(run_, args.strain)
    rec = rv.recording()
    rec.set_sinks(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"), default_blueprint=sc.blueprint())
    rv.convert(run_, rec, sc)
    rec.flush()
    rec.disconnect()
    print(f"view: {args.bag}: {span} sent to the rerun viewer in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


def _serve_web(path: Path, args) -> int:
    """The viewer binary serving `path` on loopback only, until Ctrl-C/SIGTERM or until it exits."""
    from ..io import rerun_view as rv

    stop = {"sig": None}

    def on_signal(signum, frame):
        stop["sig"] = signum

    # handlers first: a Ctrl-C while the viewer starts must still stop it
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    proc = None
    try:
        try:
            proc = rv.start_viewer([path, "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", args.web_port,
                                    "--port", args.grpc_port], args.web_port, timeout=30)
        except rv.ViewerError as e:
            raise CommandError(f"view: {e} (ports {args.web_port}/{args.grpc_port} in use?)") from None
        print(f"view: web viewer at http://127.0.0.1:{args.web_port}/?url=rerun%2Bhttp://127.0.0.1:"
              f"{args.grpc_port}/proxy (Ctrl-C to stop)", flush=True)
        while stop["sig"] is None and proc.poll() is None:
            time.sleep(0.1)
        if proc.poll() is not None and stop["sig"] is None:
            raise CommandError(f"view: the rerun web viewer exited with code {proc.returncode}")
        return 0
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        rv.stop_viewer(proc)  # its own session: the viewer and anything it started
        sys.stdout.flush()
