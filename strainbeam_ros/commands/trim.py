"""`strainbeam trim CASE [--speed U] [--rigid] [--elevator SURFACE ...] [--json] [--set KEY=VALUE ...]`:
steady level flight of a free aircraft (core/trim.py, docs/trim.md): body pitch, elevator and thrust
with the nonlinear elastic deformation; prints the trim variables, the tip deflection, the balance of
lift and weight, thrust and drag, and the residual."""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from . import CommandError


def _speed(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a speed in m/s, got {text!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"must be a positive speed in m/s, got {text!r}")
    return x


def add_parser(sub) -> None:
    sp = sub.add_parser("trim", help="steady level flight of a free aircraft: pitch, elevator, thrust and the "
                                     "elastic deformation")
    sp.add_argument("case", metavar="CASE", help="case file, or the name of one in config/cases/")
    sp.add_argument("--speed", type=_speed, default=None, metavar="U",
                    help="flight speed, m/s (default: aero.speed)")
    sp.add_argument("--rigid", action="store_true",
                    help="every stiffness times 1e4: the rigid aircraft, for comparison")
    sp.add_argument("--elevator", action="append", default=None, metavar="SURFACE",
                    help="control surface deflected as the elevator (repeatable; default: every surface "
                         "named elevator*)")
    sp.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    sp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override a case value before validation (repeatable)")


def run(args) -> int:
    from ..config import load_case, resolve_case_path
    from ..core import structure as stc
    from ..core.trim import TrimSetupError, RIGID_FACTOR, trim

    case = load_case(resolve_case_path(args.case), args.overrides)
    args.context = f"trim {case.name}"
    try:
        res = trim(case, args.speed, rigid=args.rigid, elevator=tuple(args.elevator) if args.elevator else None)
    except TrimSetupError as e:
        raise CommandError(f"trim {case.name}: {e}") from None
    asm = res.kin.asm
    tip = asm.tip_node(case.tip_member)
    p0 = stc.kinematics(asm, asm.eps0).p[tip]
    d = res.kin.p[tip] - p0
    lift, drag = float(res.aero_force[2]), float(-res.aero_force[1])
    out = {
        "case": case.name, "rigid": bool(args.rigid), "stiffness_factor": RIGID_FACTOR if args.rigid else 1.0,
        "speed": res.speed, "density": case.aero.density,
        "pitch": res.pitch, "pitch_deg": math.degrees(res.pitch),
        "root_aoa": res.root_aoa, "root_aoa_deg": math.degrees(res.root_aoa),
        "elevator": res.elevator, "elevator_deg": math.degrees(res.elevator), "deflections": res.deflections,
        "thrust": res.thrust, "engines": res.engines,
        "tip_member": case.structure.members[case.tip_member].name,
        "tip_displacement": [float(v) for v in d], "tip_position": [float(v) for v in res.kin.p[tip]],
        "weight": res.weight, "lift": lift, "drag": drag,
        "aero_force_G": [float(v) for v in res.aero_force], "thrust_force_G": [float(v) for v in res.thrust_force],
        "residual": res.residual, "body_residual": [float(v) for v in res.body_residual],
        "inflow_residual": res.inflow_residual, "iterations": res.iterations,
        "orientation": [float(v) for v in res.zeta], "velocity_B": [float(v) for v in res.v_B],
    }
    if args.json:
        sys.stdout.write(json.dumps(out, allow_nan=False) + "\n")
        return 0
    kind = f"rigid (stiffness x {RIGID_FACTOR:g})" if args.rigid else "flexible"
    print(f"case:            {case.name} ({kind}), level flight at {res.speed:g} m/s, "
          f"density {case.aero.density:.5g} kg/m^3")
    print(f"pitch:           {math.degrees(res.pitch):.6g} deg  (root angle of attack "
          f"{math.degrees(res.root_aoa):.6g} deg)")
    print(f"elevator:        {math.degrees(res.elevator):.6g} deg  (trailing edge down +; "
          + ", ".join(f"{n} {math.degrees(v):.4g}" for n, v in res.deflections.items()) + ")")
    print(f"thrust:          {res.thrust:.6g} N")
    print(f"tip deflection:  [{d[0]: .6g}, {d[1]: .6g}, {d[2]: .6g}] m in B  "
          f"(member {out['tip_member']!r}, from the undeformed tip)")
    print(f"balance:         lift {lift:.6g} + thrust's vertical {float(res.thrust_force[2]):.6g} = weight "
          f"{res.weight:.6g} N;  thrust along the flight {float(res.thrust_force[1]):.6g} = drag {drag:.6g} N")
    print(f"residual:        {res.residual:.3e} (relative, after {res.iterations} Newton iterations)")
    return 0
