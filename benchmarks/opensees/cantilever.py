"""OpenSeesPy peer of the cantilever_1m transient (paper III.A, Table 3).

Runs in its own virtualenv (benchmarks/.venv-opensees, openseespy from
benchmarks/opensees/requirements.lock), started by benchmarks/speed.py as

    .venv-opensees/bin/python benchmarks/opensees/cantilever.py OUT.json < spec.json

It imports only the standard library and openseespy.  The spec (JSON on stdin) carries the
case's numbers, read by the harness from config/cases/cantilever_1m.yaml:

    length, elements, EA, GJ, EI_flat, EI_edge, mass (kg/m), I_torsion, I_flat, I_edge (kg m),
    force (tip, vertical, N), omega (rad/s), dt, duration, tol

Model: `elements` 3-D elasticBeamColumn elements along x, geomTransf Corotational with local
z = global z (so flat bending, the vertical deflection, is about local y: Iy = EI_flat,
Iz = EI_edge; E = G = 1, A = EA, J = GJ), clamped at x = 0; lumped nodal masses (mass * Le
translational, I_torsion/I_flat/I_edge * Le about x/y/z, half at the tip node); a dead vertical
tip load force * sin(omega t) (Trig time series, plain pattern: the direction stays fixed);
Newmark average acceleration (gamma 1/2, beta 1/4), Newton, NormDispIncr test 1e-8, one
`analyze(1, dt)` per step with the tip recorded after each.

Writes one JSON object to OUT.json (to stdout without an argument; OpenSees itself prints
banners and a "Process 0 Terminating" line of its own): wall time of the analysis loop only (perf_counter around the step loop,
recording included; model building and the import not), steps, Newton iterations per step,
t and the vertical tip displacement history.
"""
import json
import math
import sys
import time

import openseespy.opensees as ops


def build(p):
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    n, L = int(p["elements"]), float(p["length"])
    le = L / n
    for i in range(n + 1):
        ops.node(i + 1, i * le, 0.0, 0.0)
    ops.fix(1, 1, 1, 1, 1, 1, 1)
    m, it, iflat, iedge = (float(p[k]) for k in ("mass", "I_torsion", "I_flat", "I_edge"))
    for i in range(2, n + 2):
        w = le if i < n + 1 else 0.5 * le
        ops.mass(i, m * w, m * w, m * w, it * w, iflat * w, iedge * w)
    ops.geomTransf("Corotational", 1, 0.0, 0.0, 1.0)
    for e in range(1, n + 1):
        # elasticBeamColumn tag i j A E G J Iy Iz transf
        ops.element("elasticBeamColumn", e, e, e + 1, float(p["EA"]), 1.0, 1.0, float(p["GJ"]),
                    float(p["EI_flat"]), float(p["EI_edge"]), 1)
    omega = float(p["omega"])
    # Trig: factor * sin(2 pi (t - tStart) / period + shift), 0 outside [tStart, tEnd]
    ops.timeSeries("Trig", 1, 0.0, 1e9, 2.0 * math.pi / omega, "-factor", float(p["force"]))
    ops.pattern("Plain", 1, 1)
    ops.load(n + 1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormDispIncr", float(p.get("tol", 1e-8)), 50)
    ops.algorithm("Newton")
    ops.integrator("Newmark", 0.5, 0.25)
    ops.analysis("Transient")
    return n + 1


def run(p):
    tip = build(p)
    dt, T = float(p["dt"]), float(p["duration"])
    steps = int(round(T / dt))
    t, dz, iters = [0.0], [0.0], []
    error = None
    t0 = time.perf_counter()
    for k in range(steps):
        if ops.analyze(1, dt) != 0:
            error = f"analyze failed at step {k + 1} (t = {(k + 1) * dt:.6g} s)"
            break
        iters.append(ops.testIter())
        t.append(ops.getTime())
        dz.append(ops.nodeDisp(tip, 3))
    wall = time.perf_counter() - t0
    return {"code": "OpenSeesPy", "version": ops.version() if hasattr(ops, "version") else None,
            "elements": int(p["elements"]), "dof": 6 * int(p["elements"]), "dt_s": dt,
            "steps": len(iters), "wall_s": wall, "iterations": iters, "t": t, "tip_dz": dz,
            "error": error}


if __name__ == "__main__":
    spec = json.load(sys.stdin)
    text = json.dumps(run(spec)) + "\n"
    if len(sys.argv) > 1:
        with open(sys.argv[1], "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
