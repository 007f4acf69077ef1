"""`strainbeam plot BAG --out DIR`: the paper's kinds of figure from a recorded run, as PNGs;
`strainbeam plot SWEEP_DIR [--out DIR]`: the pictures of a sweep (io/sweep_plots.py).

    strainbeam plot BAG --out DIR [--kinds K ...] [--case CASE [--set K=V ...]] [--fft-start S]
                        [--profile-start S] [--modes K] [--about undeformed|deformed]
    strainbeam plot SWEEP_DIR [--out DIR]     (a folder with results.parquet; default out SWEEP_DIR/plots)

Kinds: tip_displacement (Figs. 4, 18, 21), deformed_profiles (Figs. 5, 9), phase_plane
(Figs. 19, 22), tip_fft (Figs. 20, 23), modes (Appendix; needs the case: --case or the bag's
custom data `case`).
"""
from __future__ import annotations

import argparse
import math

from . import CommandError

KINDS = ("tip_displacement", "deformed_profiles", "phase_plane", "tip_fft", "modes")


def _nonneg(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(x) or x < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative number, got {text!r}")
    return x


def _count(text: str) -> int:
    try:
        k = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if k < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {k}")
    return k


def add_parser(sub) -> None:
    sp = sub.add_parser("plot", help="PNGs of the paper's figure kinds from a recorded run (tip history, "
                                     "profiles, phase plane, FFT, modes), or of a sweep's results")
    sp.add_argument("bag", metavar="BAG", help="bag folder (metadata.yaml + .mcap), a .mcap file, or a sweep's "
                                               "output folder (results.parquet)")
    sp.add_argument("--out", default=None, metavar="DIR",
                    help="folder for the PNG files (required for a bag; a sweep's default: SWEEP_DIR/plots)")
    sp.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS), metavar="KIND",
                    help=f"which figures (default all: {', '.join(KINDS)})")
    sp.add_argument("--case", default=None, metavar="CASE", help="the run's case (default: the bag's custom data)")
    sp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a value of --case (repeatable)")
    sp.add_argument("--fft-start", type=_nonneg, default=None, metavar="S",
                    help="FFT of the tip response from t = S s (default: the second half of the run)")
    sp.add_argument("--profile-start", type=_nonneg, default=None, metavar="S",
                    help="deformed profiles from t = S s to the end (default: the whole run)")
    sp.add_argument("--modes", type=_count, default=10, metavar="K", help="mode shapes to draw (default 10)")
    sp.add_argument("--about", choices=("undeformed", "deformed"), default="deformed",
                    help="modes about the undeformed or the static deformed shape (default deformed, as the "
                         "paper's Appendix)")


def _is_sweep(path: str) -> bool:
    from pathlib import Path

    return (Path(path) / "results.parquet").is_file()


def run_sweep(args) -> int:
    from pathlib import Path

    from ..io import sweep_plots
    from ..sweep.runner import read_results

    out = Path(args.out) if args.out else Path(args.bag) / "plots"
    try:
        rows, meta = read_results(args.bag)
    except Exception as e:  # noqa: BLE001 - a damaged or foreign Parquet file
        raise CommandError(f"plot: {args.bag}/results.parquet: cannot read: {type(e).__name__}: {e}") from None
    try:
        res = sweep_plots.plot_sweep(rows, meta, out)
    except sweep_plots.SweepPlotError as e:
        raise CommandError(f"plot: {args.bag}: {e}") from None
    except OSError as e:
        raise CommandError(f"plot: cannot write to {out}: {e.strerror or e}") from None
    for kind, path in res.files.items():
        print(f"{kind:18s} {path}")
    for kind, why in res.skipped.items():
        print(f"{kind:18s} skipped: {why}")
    return 0


def run(args) -> int:
    if _is_sweep(args.bag):
        return run_sweep(args)
    if args.out is None:
        raise CommandError(f"plot: {args.bag}: --out DIR is required for a bag")
    from ..io import beam_run as br
    from ..io import plots
    from .view import load

    run_ = load(args)
    if run_.case is None and args.kinds == ["modes"]:  # with other kinds, the skip is reported below
        raise CommandError("plot: modes need the case: pass --case, or record the case name in the bag")
    try:
        res = plots.plot_all(run_, args.out, args.kinds, args.fft_start, args.modes, args.about, args.profile_start)
    except br.RunError as e:
        raise CommandError(f"plot: {args.bag}: {e}") from None
    except OSError as e:
        raise CommandError(f"plot: cannot write to {args.out}: {e.strerror or e}") from None
    for kind, path in res.files.items():
        extra = f" (peak {res.peak_hz:.4g} Hz, t = {res.fft_window[0]:g}..{res.fft_window[1]:g} s)" \
            if kind == "tip_fft" else ""
        print(f"{kind:18s} {path}{extra}")
    for kind, why in res.skipped.items():
        print(f"{kind:18s} skipped: {why}")
    return 0
