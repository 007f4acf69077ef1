#!/usr/bin/env python
"""Mutation check: plant realistic one-line bugs, one at a time, in a temporary copy of the tree and
run the fast tests that should see each; report which survive.

    benchmarks/mutation_check.py                 # every mutant, planted in the committed tree (HEAD)
    benchmarks/mutation_check.py --worktree      # planted in the working tree's files instead
    benchmarks/mutation_check.py --only T01 M14  # some of them;  --list: what they are
    benchmarks/mutation_check.py --json out.json # also write the results

The working tree is never touched: the files (`git archive HEAD`, or the tracked and untracked
files of the working tree) are copied to a temporary folder, each mutant is an exact text
replacement in one file of that copy (its text must occur exactly once, else the mutant is
reported "stale": the code it targets has changed and the list needs updating), the copy's
package is put first on PYTHONPATH, and pytest runs the mutant's tests there (`-m "not slow" -x`).
A mutant is killed when the tests fail (or time out), survives when they pass.  Before the
mutants, the same tests run on the unmodified copy; they must pass.

T-mutants are the bugs of issue 14's table (each survived the suite before); M-mutants are more
of the same kind, over the core, the compiled step, aero, frames, messages, the controller and
the bag code.  A mutant of a core file gets a fresh numba cache (no stale kernel is reused); before tests that
start node or CLI processes the kernels are compiled once (core.step.warmup), as scripts/test.sh does.
Not part of CI's test run (it takes 10-30 minutes, mostly numba compiling mutated kernels).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PYTHON = ROOT / ".venv" / "bin" / "python"


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    what: str


T = "tests/"
STRIPS_AXIS = T + "core/aero/test_strips_offset_axis.py"
GOLAND = T + "core/aero/test_flutter_goland.py"
RIGID = T + "core/test_rigid_body_physics.py"
REP103 = T + "ros/test_rep103_poses.py"
FRAMES = T + "ros/test_frames_messages.py"
BAG_TIMES = T + "io/test_bag_times.py"
RATE = T + "core/test_angular_rate.py"
FEEDBACK = T + "core/test_strain_feedback.py"
INPUTS = T + "core/aero/test_inputs_turbulence.py"
AIRFOIL = T + "core/aero/test_aero_airfoil.py"

MUTANTS = (
    # --- issue 14's table -------------------------------------------------------------------------
    Mutant("T01", "strainbeam_ros/core/aero/strips.py",
           "self.d = (aero.reference_axis - 0.5) * aero.chord",
           "self.d = (0.5 - aero.reference_axis) * aero.chord",
           (STRIPS_AXIS, GOLAND), "sign of the midchord-to-reference-axis distance in the strip loads"),
    Mutant("T02", "strainbeam_ros/core/rigid_body.py",
           "zeta1 = quat_multiply(zeta, quat_from_rotvec(dt * w_mid))",
           "zeta1 = quat_multiply(quat_from_rotvec(dt * w_mid), zeta)",
           (RIGID,), "quaternion product order in the rigid-body update (spatial instead of body rate)"),
    Mutant("T03", "strainbeam_ros/core/step/s4_residual.py",
           "C_BG[i, 0] * Sy.gravity[0] + C_BG[i, 1] * Sy.gravity[1] + C_BG[i, 2] * Sy.gravity[2]",
           "C_BG[0, i] * Sy.gravity[0] + C_BG[1, i] * Sy.gravity[1] + C_BG[2, i] * Sy.gravity[2]",
           (RIGID,), "gravity rotated with the transpose of the body-to-world matrix"),
    Mutant("T04", "strainbeam_ros/ros/frames.py",
           "return R_ROS_PAPER @ np.asarray(R, float) @ R_ROS_PAPER.T",
           "return R_ROS_PAPER.T @ np.asarray(R, float) @ R_ROS_PAPER",
           (REP103, FRAMES), "the REP-103 rotation mapping inverted"),
    Mutant("T05", "strainbeam_ros/io/bag/writer.py",
           "log_time_ns if publish_time_ns is None else int(publish_time_ns)",
           "0 if publish_time_ns is None else int(publish_time_ns)",
           (BAG_TIMES,), "default publish time 0 in every bag"),
    Mutant("T06", "strainbeam_ros/ros/launcher.py",
           '"exclude": "[/rosout,/parameter_events,aero/motion,aero/loads]"',
           '"exclude": "[/rosout,/parameter_events]"',
           (T + "ros/test_record_equivalence.py",), "the recorder no longer excluding the solver-aero protocol topics"),
    Mutant("T07", "strainbeam_ros/core/aero/strips.py",
           "defl[f] = (min(max(delta, cs.min_deflection), cs.max_deflection), delta_dot)",
           "defl[f] = (min(delta, cs.max_deflection), delta_dot)",
           (INPUTS,), "the lower deflection clip dropped (core input)"),
    Mutant("T08", "strainbeam_ros/control/strain_feedback.py",
           "return WashoutState(t, mean), _clip(-g.gain * (eps - mean), g.limit)",
           "return WashoutState(t, mean), -g.gain * (eps - mean)",
           (FEEDBACK,), "the example controller's output not clipped"),
    Mutant("T09", "strainbeam_ros/core/flutter.py",
           "w = sa.real / (sa.real - sb.real)",
           "w = sb.real / (sb.real - sa.real)",
           (GOLAND,), "flutter crossing interpolated from the wrong end"),
    Mutant("T10", "strainbeam_ros/core/step/s3_aero.py",
           "out[0] += 0.5 * (w1 * d2 - w2 * d1)",
           "out[0] += 0.5 * (w2 * d1 - w1 * d2)",
           (RATE,), "angular-rate sign in the kinematics (one component)"),
    # --- more of the same kind --------------------------------------------------------------------
    Mutant("M01", "strainbeam_ros/ros/messages.py",
           "if not lo <= d <= hi:",
           "if not d <= hi:",
           (FRAMES,), "JointState command: lower limit not checked"),
    Mutant("M02", "strainbeam_ros/ros/messages.py",
           "if not lo <= d <= hi:",
           "if not lo <= d:",
           (FRAMES,), "JointState command: upper limit not checked"),
    Mutant("M03", "strainbeam_ros/core/aero/strips.py",
           "defl[f] = (min(max(delta, cs.min_deflection), cs.max_deflection), delta_dot)",
           "defl[f] = (max(delta, cs.min_deflection), delta_dot)",
           (INPUTS,), "the upper deflection clip dropped (core input)"),
    Mutant("M04", "strainbeam_ros/core/step/s3_aero.py",
           "m_ra = m_mc + d * l_mc",
           "m_ra = m_mc - d * l_mc",
           (STRIPS_AXIS,), "Eq. 15 transfer of the moment to the reference axis with the wrong sign (compiled)"),
    Mutant("M05", "strainbeam_ros/core/step/s3_aero.py",
           "l0 += 0.5 * Ae.b_vec[n] * lam_j[n]",
           "l0 += Ae.b_vec[n] * lam_j[n]",
           (STRIPS_AXIS,), "Peters lambda_0 without its 1/2"),
    Mutant("M06", "strainbeam_ros/core/step/s3_aero.py",
           "rl[n] = (yd / b) * lam_j[n] - wdot * Ae.c_vec[n]",
           "rl[n] = (yd / b) * lam_j[n] + wdot * Ae.c_vec[n]",
           (STRIPS_AXIS,), "inflow equation driven by -w_dot"),
    Mutant("M07", "strainbeam_ros/core/step/s3_aero.py",
           "wdot = -zrate + (0.5 * b - d) * add",
           "wdot = -zrate + (0.5 * b + d) * add",
           (STRIPS_AXIS,), "three-quarter-chord point on the wrong side of the axis in w_dot"),
    Mutant("M08", "strainbeam_ros/core/step/s3_aero.py",
           "out[k - 1, i] += 0.25 * w * f[j, i]",
           "out[k - 1, i] += 0.5 * w * f[j, i]",
           (STRIPS_AXIS,), "strip load lumping weights (1/4, 1/2, 1/4) broken"),
    Mutant("M09", "strainbeam_ros/core/aero/airfoil.py",
           "l_mc = prb2 * (-zdd + yd * ad - d * add)",
           "l_mc = prb2 * (-zdd - yd * ad - d * add)",
           (AIRFOIL, STRIPS_AXIS), "apparent-mass lift: sign of the U alpha_dot term"),
    Mutant("M10", "strainbeam_ros/core/aero/airfoil.py",
           "return l, _num(m) + _num(d) * l, _num(dd)",
           "return l, _num(m) - _num(d) * l, _num(dd)",
           (AIRFOIL,), "to_reference_axis with the wrong sign"),
    Mutant("M11", "strainbeam_ros/core/rigid_body.py",
           "P1 = P_B + dt * (quat_to_matrix(half) @ v_mid)",
           "P1 = P_B + dt * (quat_to_matrix(half).T @ v_mid)",
           (RIGID, T + "core/test_transient.py::test_quaternion_rotation_about_a_fixed_axis_matches_the_exact_angle"),
           "body velocity taken to G with C^BG instead of C^GB"),
    Mutant("M12", "strainbeam_ros/core/step/s3_aero.py",
           "out[1] += 0.5 * (w2 * d0 - w0 * d2)",
           "out[1] += 0.5 * (w2 * d0 + w0 * d2)",
           (RATE,), "angular rate: a sign inside the cross product"),
    Mutant("M13", "strainbeam_ros/ros/frames.py",
           "return np.asarray(v, float) @ R_ROS_PAPER.T",
           "return np.asarray(v, float) @ R_ROS_PAPER",
           (FRAMES, REP103), "REP-103 vector mapping inverted"),
    Mutant("M14", "strainbeam_ros/ros/frames.py",
           "q = [(a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 1, 0] - a[:, 0, 1]) / s, 0.25 * s]",
           "q = [(a[:, 1, 2] - a[:, 2, 1]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 1, 0] - a[:, 0, 1]) / s, 0.25 * s]",
           (FRAMES, REP103), "quaternion from matrix: one component of the vector part flipped"),
    Mutant("M15", "strainbeam_ros/ros/messages.py",
           "v_body = frames.vector_to_ros(C_GB.T @ np.asarray(v_G, float))",
           "v_body = frames.vector_to_ros(C_GB @ np.asarray(v_G, float))",
           (REP103,), "Odometry twist not in the child (body) frame"),
    Mutant("M16", "strainbeam_ros/io/beam_run.py",
           "return -R[..., :, 1], R[..., :, 0], R[..., :, 2]",
           "return R[..., :, 1], R[..., :, 0], R[..., :, 2]",
           (REP103,), "the view's section axes: w_x along +y (the left wing)"),
    Mutant("M17", "strainbeam_ros/control/strain_feedback.py",
           "mean = s.mean + dt / (g.washout + dt) * (eps - s.mean)",
           "mean = s.mean + dt / g.washout * (eps - s.mean)",
           (FEEDBACK,), "washout as forward instead of backward Euler"),
    Mutant("M18", "strainbeam_ros/control/strain_feedback.py",
           "return min(max(x, -lim), lim)",
           "return min(x, lim)",
           (FEEDBACK,), "controller clip: lower limit dropped"),
    Mutant("M19", "strainbeam_ros/core/integrators/generalized_alpha.py",
           "g = 0.5 + af - am",
           "g = 0.5 + am - af",
           (T + "core/test_integrator.py",), "generalized-alpha gamma with alpha_m and alpha_f swapped"),
    Mutant("M20", "strainbeam_ros/core/sensors.py",
           "e = ex + z * ky - y * kz",
           "e = ex + z * ky + y * kz",
           (T + "core/test_sensors.py",), "strain gauge: edge-bending strain sign"),
    Mutant("M21", "strainbeam_ros/core/flutter.py",
           "kind = (np.abs(s.imag) > 1e-3) if oscillatory else (np.abs(s.imag) <= 1e-3)",
           "kind = (np.abs(s.imag) > 1e-3) if oscillatory else (np.abs(s.imag) >= 0.0)",
           (GOLAND,), "divergence search counts oscillatory roots as real"),
    Mutant("M27", "strainbeam_ros/core/flutter.py",
           "div_U = c[0]",
           "div_U = b.speed",
           (GOLAND,), "divergence reported at the first unstable sweep speed, not interpolated"),
    Mutant("M22", "strainbeam_ros/io/bag/types.py",
           'sec, nsec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)',
           'sec, nsec = struct.unpack_from("<iI", data, 4)',
           (T + "io/test_bag.py",), "leading stamp read little-endian whatever the CDR header says"),
    Mutant("M23", "strainbeam_ros/io/bag/writer.py",
           "min(m.chunk_start_ns, log_time_ns) >= self.max_chunk_duration_ns",
           "min(m.chunk_start_ns, log_time_ns) > 2 * self.max_chunk_duration_ns",
           (T + "io/test_bag.py",), "chunks allowed to span twice max_chunk_duration (more lost after SIGKILL)"),
    Mutant("M24", "strainbeam_ros/core/step/s5_newton.py",
           "gp = h * g * (1 - af) / (1 - am)",
           "gp = h * g * (1 - am) / (1 - af)",
           (T + "core/test_integrator.py",), "Newton iteration matrix coefficient gamma' inverted"),
    Mutant("M25", "strainbeam_ros/core/aero/strips.py",
           "self.span_factor = (2 / np.pi) * np.arccos(np.exp(-0.5 * np.pi * (L - self.strip_s) / self.b))",
           "self.span_factor = (2 / np.pi) * np.arccos(np.exp(-0.5 * np.pi * self.strip_s / self.b))",
           (INPUTS,), "tip-loss factor measured from the root"),
    Mutant("M26", "strainbeam_ros/ros/messages.py",
           "p = frames.vector_to_ros(positions_G).tolist()",
           "p = np.asarray(positions_G, float).tolist()",
           (FRAMES, REP103), "PoseArray positions left in the paper's axes"),
    # --- issue 12, item 8: the aircraft in the loop -------------------------------------------------
    Mutant("A01", "strainbeam_ros/core/step/s3_aero.py",
           "X = xb + fw[0] * p[0] + fw[1] * p[1] + fw[2] * p[2]",
           "X = U * t + p[1]",
           (T + "core/aero/test_free_flight_gust.py",), "a free flyer meets the gust at U t, not where it flies"),
    Mutant("A02", "strainbeam_ros/core/aero/strips.py",
           "return 1.0 if wz[2] >= 0.0 else -1.0",
           "return 1.0",
           (T + "core/test_controls.py",), "a left half's control gain without its rolled-by-pi sign"),
    Mutant("A03", "strainbeam_ros/control/attitude_hold.py",
           "d = g.k_theta * (theta - trim.pitch) + g.k_q * q",
           "d = g.k_theta * (theta - trim.pitch) - g.k_q * q",
           (T + "core/test_attitude_hold.py",), "pitch-rate feedback with the wrong sign"),
)


def copy_tree(dest: Path, worktree: bool) -> None:
    """The repository's files (not .git, .venv, runs) into dest: HEAD, or the working tree's files."""
    if worktree:
        files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                               capture_output=True).stdout.decode().split("\0")
        for f in files:
            if f and (ROOT / f).is_file():
                (dest / f).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(ROOT / f, dest / f)
        return
    archive = dest / ".head.tar"
    subprocess.run(["git", "archive", "--format=tar", "-o", str(archive), "HEAD"], cwd=ROOT, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(dest, filter="data")
    archive.unlink()


def run_tests(tree: Path, tests, numba_cache: Path, timeout: float) -> tuple[str, str, float]:
    """('pass' | 'fail' | 'timeout', the first failing test or the output's tail, seconds)."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1", NUMBA_CACHE_DIR=str(numba_cache),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_PYTHON_CHECK_FIELDS="1", OPENBLAS_NUM_THREADS="1")
    cmd = [str(PYTHON), "-m", "pytest", *tests, "-x", "-q", "-m", "not slow", "-p", "no:cacheprovider"]
    t0 = time.monotonic()
    spawns = any(t.startswith(("tests/ros/", "tests/cli/")) for t in tests)  # node / CLI processes
    if spawns and (tree / "strainbeam_ros" / "core" / "step" / "warmup.py").exists():
        # compile the step kernels once, as scripts/test.sh does: node processes the tests start then
        # load them instead of each compiling under the tests' wall-clock timeouts (in-process tests
        # compile what they use themselves)
        try:
            w = subprocess.run([str(PYTHON), "-m", "strainbeam_ros.core.step.warmup"], cwd=tree, env=env,
                               capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return "timeout", f"kernel warm-up took over {timeout:.0f} s", time.monotonic() - t0
        if w.returncode != 0:
            return "fail", "kernel warm-up failed: " + " | ".join((w.stdout + w.stderr).splitlines()[-2:]), \
                time.monotonic() - t0
    try:
        r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout,
                           start_new_session=True)
    except subprocess.TimeoutExpired:
        return "timeout", f"no result within {timeout:.0f} s", time.monotonic() - t0
    dt = time.monotonic() - t0
    if r.returncode == 0:
        return "pass", "", dt
    lines = (r.stdout + r.stderr).splitlines()
    first = next((ln for ln in lines if ln.startswith(("FAILED ", "ERROR "))), None)
    return "fail", first or " | ".join(lines[-3:]), dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+", metavar="ID", help="run these mutants only")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--worktree", action="store_true", help="plant in the working tree's files, not HEAD's")
    ap.add_argument("--timeout", type=float, default=900.0, help="s per test run (default 900)")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    args = ap.parse_args(argv)
    # a SIGTERM unwinds like Ctrl-C: the running tests are killed and the temporary copy is removed
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    mutants = [m for m in MUTANTS if not args.only or m.id in args.only]
    if args.list:
        for m in mutants:
            print(f"{m.id}  {m.file}: {m.what}\n      tests: {' '.join(m.tests)}")
        return 0
    if not mutants:
        print("no such mutant", file=sys.stderr)
        return 2
    results = []
    with tempfile.TemporaryDirectory(prefix="strainbeam-mutation-") as tmp:
        tree = Path(tmp) / "tree"
        tree.mkdir()
        copy_tree(tree, args.worktree)
        warm = Path(tmp) / "numba-baseline"
        all_tests = sorted({t for m in mutants for t in m.tests})
        print(f"baseline: {len(all_tests)} test files on the unmodified {'working tree' if args.worktree else 'HEAD'}",
              flush=True)
        status, why, dt = run_tests(tree, all_tests, warm, args.timeout)
        if status != "pass":
            print(f"baseline does not pass ({status}, {dt:.0f} s): {why}", file=sys.stderr)
            return 1
        print(f"baseline passes ({dt:.0f} s)\n", flush=True)
        for i, m in enumerate(mutants):
            path = tree / m.file
            original = path.read_text() if path.exists() else None
            n = original.count(m.old) if original is not None else 0
            if n != 1:
                res = dict(asdict(m), status="stale", detail=f"target text found {n} times", seconds=0.0)
            else:
                path.write_text(original.replace(m.old, m.new))
                # a mutated compiled (or core) file: fresh numba cache, callers in other files recompile too
                cache = Path(tmp) / f"numba-{m.id}" if m.file.startswith("strainbeam_ros/core/") else warm
                try:
                    status, why, dt = run_tests(tree, m.tests, cache, args.timeout)
                finally:
                    path.write_text(original)
                    if cache != warm:
                        shutil.rmtree(cache, ignore_errors=True)
                res = dict(asdict(m), status={"pass": "SURVIVED", "fail": "killed", "timeout": "killed (timeout)"}[status],
                           detail=why, seconds=round(dt, 1))
            results.append(res)
            print(f"[{i + 1}/{len(mutants)}] {m.id} {res['status']:<16} {m.what}"
                  + (f"\n      {res['detail']}" if res["detail"] else ""), flush=True)
    applicable = [r for r in results if r["status"] != "stale"]
    killed = [r for r in applicable if r["status"].startswith("killed")]
    survived = [r["id"] for r in applicable if r["status"] == "SURVIVED"]
    stale = [r["id"] for r in results if r["status"] == "stale"]
    score = len(killed) / len(applicable) if applicable else 0.0
    print(f"\nmutation score: {len(killed)}/{len(applicable)} killed ({100 * score:.0f} %)"
          + (f"; survived: {' '.join(survived)}" if survived else "")
          + (f"; stale (target text changed, update the list): {' '.join(stale)}" if stale else ""))
    if args.json:
        Path(args.json).write_text(json.dumps({"score": score, "killed": len(killed), "applicable": len(applicable),
                                               "survived": survived, "stale": stale, "mutants": results}, indent=1))
    return 0 if not survived else 3


if __name__ == "__main__":
    sys.exit(main())
