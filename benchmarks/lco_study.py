"""Sensitivity of the 25 m/s LCO of hale_wing_aero (FEM, embedded aero) to the discretization and the
aero model's options (issue 12, item 9; docs/lco_study.md).

Each case is the shipped case with `--set`-style overrides, simulated for 100 s from the static
aeroelastic state, one case after another (one core).  The LCO figures are measured as
tests/core/aero/test_lco.py measures them (its `lco`: half the peak-to-peak of the vertical tip
displacement after 85 s, frequency from the zero-padded FFT of 20 periods after 85 s), plus the
maximum vertical tip velocity and tip speed after 85 s and over the whole run (paper Figs. 19, 22
normalize by "the maximum value from the FEM solution", 6.27 m/s).

    .venv/bin/python benchmarks/lco_study.py                  # every case below
    .venv/bin/python benchmarks/lco_study.py --cases base,dt5  # a selection
    .venv/bin/python benchmarks/lco_study.py --set aero.speed=26 --name u26   # one ad-hoc case

Results are printed and written to benchmarks/results/lco_study.txt (--out to change; --append adds
rows to an existing file instead of rewriting it).  Exit codes: 2 an unknown case or a bad --set
(one line naming it), 3 a case's solver stopped.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "core" / "aero")]

from strainbeam_ros.config import ConfigError, load_case  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402
from test_lco import lco  # noqa: E402  (the paper-validation measure, one definition)

CASE = ROOT / "config" / "cases" / "hale_wing_aero.yaml"
PAPER_MAX_VELOCITY = 6.27  # m/s, Su & Cesnik Figs. 19, 22

# name: (what it varies, overrides)
CASES = {
    "base": ("shipped case: dt 10 ms, 20 el., 6 states, rho_inf 0.9", []),
    "rho1": ("rho_inf = 1 (no numerical dissipation)", ["transient.rho_inf=1.0"]),
    "dt5": ("dt 5 ms", ["transient.dt=0.005"]),
    "dt2.5": ("dt 2.5 ms", ["transient.dt=0.0025"]),
    "el16": ("16 elements = 16 strips", ["structure.members.0.elements=16"]),
    "el32": ("32 elements = 32 strips", ["structure.members.0.elements=32"]),
    "el64": ("64 elements = 64 strips", ["structure.members.0.elements=64"]),
    "n4": ("4 inflow states", ["aero.inflow_states=4"]),
    "n8": ("8 inflow states", ["aero.inflow_states=8"]),
    "n10": ("10 inflow states", ["aero.inflow_states=10"]),
    "tiploss": ("Prandtl tip loss on", ["aero.tip_loss=true"]),
    "u24.5": ("U = 24.5 m/s (distance to the flutter boundary)", ["aero.speed=24.5"]),
    "u25.5": ("U = 25.5 m/s", ["aero.speed=25.5"]),
    "u26": ("U = 26 m/s", ["aero.speed=26.0"]),
    "pitch2.5": ("root pitch 2.5 deg", ["structure.members.0.root.pitch=0.04363323129985824"]),
    "gravity": ("gravity on (the paper's flutter and LCO results are without it)",
                ["structure.gravity=[0.0, 0.0, -9.80665]"]),
    # the apparent-mass terms of Eq. 13 (pi rho b^2 z_ddot, pi rho b^4/8 alpha_ddot at d = 0) act as added
    # section mass 0.0698 kg/m and inertia 0.0022 kg m; taking them off the structure instead is the
    # proxy for running without them (the compiled strip kernel has no switch for it)
    "am-proxy": ("proxy for no apparent mass: m - pi rho b^2, I - pi rho b^4/8",
                 ["structure.sections.wing.mass=0.680178", "structure.sections.wing.inertia.torsion=0.097818"]),
}

COLUMNS = ("case", "dt_ms", "el", "N", "U", "amp_m", "f_Hz", "vz85", "v85", "vz_all", "v_all", "z_static", "wall_s")


def run_case(name: str, overrides: list[str], duration: float) -> dict:
    case = load_case(CASE, overrides)
    system, _, _ = solvers.build_system(case)
    w0 = time.perf_counter()
    r = solvers.simulate(case, system, duration=duration, record_nodes=False)
    wall = time.perf_counter() - w0
    if r.error is not None:
        print(f"lco_study: case {name}: the solver stopped: {r.error}", file=sys.stderr)
        raise SystemExit(3)
    t, d, v = np.array(r.t), np.array(r.tip_displacement), np.array(r.tip_velocity)
    amp, f, _ = lco(t, d)
    late = t >= 85.0
    return dict(case=name, dt_ms=1e3 * case.transient.dt, el=case.structure.members[0].elements,
                N=case.aero.inflow_states, U=case.aero.speed, amp_m=amp, f_Hz=f,
                vz85=np.abs(v[late, 2]).max(), v85=np.linalg.norm(v[late], axis=1).max(),
                vz_all=np.abs(v[:, 2]).max(), v_all=np.linalg.norm(v, axis=1).max(),
                z_static=d[0, 2], wall_s=wall)


def fmt(row: dict) -> str:
    spec = dict(case="{:<9}", dt_ms="{:>6.2f}", el="{:>3d}", N="{:>3d}", U="{:>5.1f}", amp_m="{:>6.3f}",
                f_Hz="{:>6.3f}", vz85="{:>6.2f}", v85="{:>6.2f}", vz_all="{:>6.2f}", v_all="{:>6.2f}",
                z_static="{:>8.3f}", wall_s="{:>6.1f}")
    return " ".join(spec[c].format(row[c]) for c in COLUMNS)


HEADER = ("{:<9} {:>6} {:>3} {:>3} {:>5} {:>6} {:>6} {:>6} {:>6} {:>6} {:>6} {:>8} {:>6}".format(*COLUMNS))
LEGEND = ("# amp_m: half peak-to-peak of the vertical tip displacement after 85 s; f_Hz: its FFT frequency "
          "(tests/core/aero/test_lco.py::lco);\n# vz85/v85: max |vertical tip velocity| / max tip speed after 85 s; "
          "vz_all/v_all: the same over the whole run (m/s;\n# paper Figs. 19, 22: 6.27 m/s); z_static: static "
          "aeroelastic tip z (m); wall_s: wall time of the transient")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help="comma-separated case names (default: all): "
                    + ", ".join(CASES))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an ad-hoc case: these overrides on the shipped case (with --name)")
    ap.add_argument("--name", default="custom", help="name of the ad-hoc --set case")
    ap.add_argument("--duration", type=float, default=100.0, help="simulated seconds per case (default 100)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "lco_study.txt"))
    ap.add_argument("--append", action="store_true", help="add the rows to --out instead of rewriting it")
    a = ap.parse_args(argv)
    if a.set:
        todo = [(a.name, " ".join(a.set), a.set)]
    else:
        names = [c.strip() for c in a.cases.split(",") if c.strip()]
        unknown = [c for c in names if c not in CASES]
        if unknown:
            print(f"lco_study: --cases: unknown case {unknown[0]!r} (known: {', '.join(CASES)})", file=sys.stderr)
            return 2
        todo = [(c, CASES[c][0], CASES[c][1]) for c in names]
    out = Path(a.out)
    lines = [] if a.append and out.exists() else [LEGEND, HEADER]
    print(HEADER, flush=True)
    rows = []
    for name, what, ov in todo:
        try:
            row = run_case(name, ov, a.duration)
        except ConfigError as e:
            print(f"lco_study: case {name}: {e}", file=sys.stderr)
            return 2
        line = fmt(row) + f"  # {what}"
        print(line, flush=True)
        rows.append(line)
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out, "a" if a.append and out.exists() else "w") as fh:
        fh.write("\n".join(lines + rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
