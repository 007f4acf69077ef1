#!/usr/bin/env python3
"""The README pictures from a real run: a headless rerun screenshot and one PNG of each plot kind.

    .venv/bin/python scripts/make_figures.py [--duration 40] [--out docs/images] [--bag DIR]

Simulates the paper's highly flexible wing at 25 m/s (config/cases/hale_wing_aero.yaml, full FEM,
aero in the aero node's partitioned coupling) through the project's offline recorder
(ros/offline.record: the bag a recorded `strainbeam launch` would hold), with the seed tip
velocity raised from 0.01 to 1 m/s so the limit-cycle oscillation is developed within ~25 s
instead of ~60 s.  Then converts the bag with `strainbeam view`'s code, renders it headless
(lavapipe) at the moment of the largest tip displacement of the last LCO period, and draws the
`strainbeam plot` figures (FFT and profiles over the settled LCO).  About 3 minutes on 2 cores.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

CASE = "hale_wing_aero"
OVERRIDES = ["transient.perturbation=1.0"]  # m/s of tip velocity along mode 1: a faster-growing LCO
MAX_PNG = 300_000  # bytes per committed picture


def shrink_png(path: Path, colors: int = 256) -> None:
    """Palette-quantize a PNG in place (screenshots: ~1 MB of RGBA -> well under MAX_PNG)."""
    from PIL import Image

    img = Image.open(path).convert("RGB")
    img.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(path, optimize=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=40.0, help="simulated s (default 40)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "images"), help="folder of the pictures")
    ap.add_argument("--bag", default=None, help="keep the bag in this folder (default: a temporary one)")
    ap.add_argument("--settled", type=float, default=25.0, help="s after which the LCO is settled (FFT, profiles)")
    args = ap.parse_args(argv)

    from strainbeam_ros.config import load_case, resolve_case_path
    from strainbeam_ros.io import beam_run as br
    from strainbeam_ros.io import plots
    from strainbeam_ros.io import rerun_view as rv
    from strainbeam_ros.ros import offline

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = tempfile.TemporaryDirectory(prefix="strainbeam_figures_")
    bag = Path(args.bag) if args.bag else Path(tmp.name) / "bag"
    env = dict(os.environ, XDG_CONFIG_HOME=str(Path(tmp.name) / "xdg"), RUST_LOG="error")

    case = load_case(resolve_case_path(CASE), OVERRIDES)
    t0 = time.perf_counter()
    if not (bag / "metadata.yaml").is_file():
        print(f"simulating {args.duration:g} s of {CASE} ({', '.join(OVERRIDES)}) into {bag} ...", flush=True)
        res = offline.record(case, bag, duration=args.duration, aero_mode="node")
        if res.error:
            print(f"make_figures: the run stopped: {res.error}", file=sys.stderr)
            return 1
        print(f"  {res.steps} steps in {time.perf_counter() - t0:.0f} s", flush=True)
    run = br.load_run(bag, case=CASE, overrides=OVERRIDES)

    # the screenshot: the 3-D view at the top of the last LCO swing, the plots of the whole run
    d, _ = br.tip_displacement(run)
    last = run.t >= run.t[-1] - 2.5
    t_shot = float(run.t[last][np.argmax(d[last, 2])])
    rrd = Path(tmp.name) / "run.rrd"
    rv.save_rrd(run, rrd, panels=False)
    shot = out / "rerun_lco.png"
    rv.screenshot(rrd, shot, size=(1280, 800), time_s=t_shot, env=env)
    shrink_png(shot)
    print(f"{shot} (t = {t_shot:.2f} s)", flush=True)

    res = plots.plot_all(run, out, fft_start=args.settled, profile_start=run.t[-1] - 2.5, mode_count=10,
                         about="deformed")
    for kind, path in res.files.items():
        print(path, flush=True)
    amp = 0.5 * np.ptp(d[run.t >= args.settled, 2])
    summary = {"case": CASE, "overrides": OVERRIDES, "duration_s": float(run.t[-1]), "samples": len(run.t),
               "screenshot_time_s": t_shot, "lco_frequency_hz": res.peak_hz, "lco_tip_amplitude_m": float(amp),
               "max_tip_velocity_m_s": float(np.linalg.norm(br.tip_velocity(run), axis=1).max())}
    print(json.dumps(summary, indent=1))
    too_big = [p for p in [shot, *res.files.values()] if p.stat().st_size > MAX_PNG]
    for p in too_big:
        shrink_png(p)
    for p in [shot, *res.files.values()]:
        if p.stat().st_size > MAX_PNG:
            print(f"make_figures: {p} is {p.stat().st_size} bytes (> {MAX_PNG})", file=sys.stderr)
            return 1
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
