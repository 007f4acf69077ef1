"""Flutter: stability of the linearized structure + inflow system about a static state.

About an equilibrium (q*, 0, lambda = 0) the residual r(q, q_dot, lambda, x) of
`system.BeamSystem` is linearized in y = (q, q_dot, lambda) and in the
accelerations x = (q_ddot, lambda_dot), giving the first-order pencil

    E y_dot = F y,   E = [[I, 0], [0, dr/dx]],   F = [[0, I, 0], -[dr/dq, dr/dq_dot, dr/dlambda]],

whose eigenvalues s are the aeroelastic roots (paper Table 7; Su & Cesnik's
approach of Ref. 4).  r is affine in x, so dr/dx is exact from unit columns; the
state derivatives are central differences.  'Linear' flutter linearizes about
the undeformed shape, 'nonlinear' about the static aeroelastic deformation at
each speed.  A free structure adds its body velocities and orientation to y
(`linearize`): about a trim, its flight-dynamic roots (core.flight_dynamics).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .model import Case
from .rigid_body import quat_from_rotvec, quat_multiply
from .system import BeamSystem, Pose


@dataclass(frozen=True)
class Roots:
    speed: float
    eigenvalues: np.ndarray  # complex, rad/s
    tip_displacement: np.ndarray  # of the state linearized about
    labels: tuple[str, ...] = ()  # per eigenvalue: its dominant structural mode ("2nd flat bending"), or "inflow"
    participation: tuple[tuple[tuple[str, float], ...], ...] = ()  # per eigenvalue: (mode, share) above 5 %


@dataclass(frozen=True)
class Crossing:
    """A root crossing the imaginary axis between two speeds of the sweep."""

    kind: str  # "flutter" (oscillatory root) | "divergence" (real root)
    speed: float  # m/s, linearly interpolated where Re s = 0
    frequency_hz: float  # interpolated like the speed (0 for divergence)
    mode: str  # the root's label at the unstable end
    between: tuple[float, float]  # the sweep speeds around the crossing
    destabilizing: bool = True  # False: an unstable root turning stable again (e.g. a hump mode)
    participation: tuple[tuple[str, float], ...] = ()  # (mode, strain-energy share) at the unstable end


@dataclass(frozen=True)
class FlutterResult:
    flutter_speed: float | None
    flutter_frequency_hz: float | None
    divergence_speed: float | None
    sweep: tuple[Roots, ...]
    crossings: tuple[Crossing, ...] = ()  # every crossing, in sweep order
    unstable_at_start: tuple[tuple[complex, str], ...] = ()  # unstable at the first speed: below the sweep
    flutter_mode: str | None = None
    divergence_mode: str | None = None
    noise_damping_ratio: float = 0.0  # the rule's number (NOISE_DAMPING_RATIO)


def linearize(system: BeamSystem, q0: np.ndarray, t: float = 0.0, step: float = 1e-6, *,
              u0: np.ndarray | None = None, pose: Pose | None = None, inputs: dict | None = None,
              controls=None):
    """The pencil E y_dot = F y (module docstring) about the state (q0, q_dot = 0, u0, pose) held by `inputs`.

    A free structure (system.n_body = 6) adds the body (Eq. 10, 17): y = (q, q_dot, beta, lambda, phi),
    beta = (v_B, omega_B) in B among the first-order unknowns as the system carries them, and phi the
    small rotation of B resolved in G that takes the pose's quaternion zeta0 to zeta = exp(phi) zeta0.
    The paper's kinematics zeta_dot = -1/2 Omega_zeta(omega_B) zeta (Eq. 17) linearized about
    omega_B = 0 is phi_dot = C^GB(zeta0) omega_B: the last three rows.  Where B is (P_B) enters neither
    gravity nor the air (constant density, still air): it is left out, as are zeta's norm and the
    heading, which gravity does not see (a zero root).  u0 = (beta0, lambda0) defaults to rest.

    `controls` = (inputs_of, c0): inputs_of(c) gives the evaluation's inputs for the control vector c
    (core.trim's elevator and thrust); then `inputs` defaults to inputs_of(c0) and the input matrix G
    (E y_dot = F y + G dc) is returned too, as (E, F, G), by central differences about c0.
    """
    nq, nl, nb = system.nq, system.n_inflow, system.n_body
    nu = nb + nl
    nphi = 3 if nb else 0
    pose = Pose() if pose is None else pose
    zq = np.zeros(nq)
    u0 = np.zeros(nu) if u0 is None else np.asarray(u0, float)
    if controls is not None:
        inputs_of, c0 = controls
        c0 = np.asarray(c0, float)
        if inputs is None:
            inputs = inputs_of(c0)
    zeta0 = np.asarray(pose.zeta, float)
    nx = nq + nu

    def pose_of(phi):
        return Pose(zeta=quat_multiply(quat_from_rotvec(phi), zeta0), P_B=pose.P_B) if nphi else pose

    def res(q, qd, u, phi, x, inp=inputs):
        return system.evaluate(q, qd, u, pose_of(phi), t, with_mass=False, inputs=inp).residual(x)

    ev0 = system.evaluate(q0, zq, u0, pose, t, with_mass=False, inputs=inputs)
    r0 = ev0.residual(np.zeros(nx))
    Rx = np.column_stack([ev0.residual(e) - r0 for e in np.eye(nx)])

    def d(fun, x0):
        cols = []
        for j in range(x0.size):
            h = step * max(1.0, abs(x0[j]))
            e = np.zeros(x0.size)
            e[j] = h
            cols.append((fun(e) - fun(-e)) / (2 * h))
        return np.column_stack(cols) if cols else np.zeros((nx, 0))

    xz = np.zeros(nx)
    ph0 = np.zeros(nphi)
    Rq = d(lambda e: res(q0 + e, zq, u0, ph0, xz), q0)
    Rqd = d(lambda e: res(q0, e, u0, ph0, xz), zq)
    Ru = d(lambda e: res(q0, zq, u0 + e, ph0, xz), u0)
    Rphi = d(lambda e: res(q0, zq, u0, e, xz), ph0)
    n = 2 * nq + nu + nphi
    E = np.zeros((n, n))
    F = np.zeros((n, n))
    E[:nq, :nq] = np.eye(nq)
    E[nq:nq + nx, nq:nq + nx] = Rx  # columns: q_ddot, beta_dot, lambda_dot
    F[:nq, nq:2 * nq] = np.eye(nq)
    F[nq:nq + nx, :nq] = -Rq
    F[nq:nq + nx, nq:2 * nq] = -Rqd
    F[nq:nq + nx, 2 * nq:2 * nq + nu] = -Ru
    if nphi:
        E[-3:, -3:] = np.eye(3)
        F[nq:nq + nx, -3:] = -Rphi
        F[-3:, 2 * nq + 3:2 * nq + 6] = pose.C_GB  # phi_dot = C^GB omega_B
    if controls is None:
        return E, F
    G = np.zeros((n, c0.size))
    G[nq:nq + nx] = -d(lambda e: res(q0, zq, u0, ph0, xz, inputs_of(c0 + e)), c0)
    return E, F, G


def roots(system: BeamSystem, q0: np.ndarray) -> np.ndarray:
    E, F = linearize(system, q0)
    s = sla.eig(F, E, right=False)
    return s[np.isfinite(s)]


def roots_and_labels(system: BeamSystem, q0: np.ndarray):
    """The roots and, for each, the normal mode about q0 (Eq. 19-20, same constant K) that carries the
    largest share of the strain energy of its eigenvector's strain part (modal participation), named by
    its dominant strain component and its rank among the modes of that component; "inflow" where the
    eigenvector has (next to) no structural part."""
    E, F = linearize(system, q0)
    s, V = sla.eig(F, E)
    keep = np.isfinite(s)
    s, V = s[keep], V[:, keep]
    nq = system.nq
    names, share = mode_participation(system, q0, V[:nq])
    # structural part against the inflow part: |(q, q_dot)| of a unit eigenvector
    structural = np.linalg.norm(V[:2 * nq], axis=0) / np.maximum(np.linalg.norm(V, axis=0), 1e-300)
    labels = tuple("inflow" if structural[j] < INFLOW_ONLY else names[int(np.argmax(share[:, j]))]
                   for j in range(s.shape[0]))
    parts = tuple(() if structural[j] < INFLOW_ONLY else participation_of(names, share[:, j])
                  for j in range(s.shape[0]))
    return s, labels, parts


def mode_participation(system: BeamSystem, q0: np.ndarray, Vq: np.ndarray):
    """(names, share): the normal modes about q0 (elastic ones of a free structure), named "2nd flat
    bending", and each mode's share (rows) of the strain energy of the strain parts Vq (columns, in q)."""
    from . import modal as mdl
    modes = mdl.normal_modes(system.asm, system.eps(q0))
    names = []
    seen: dict[str, int] = {}
    for lab in modes.labels:
        seen[lab] = seen.get(lab, 0) + 1
        names.append(f"{_ordinal(seen[lab])} {lab.replace('_', ' ')}")
    K = system.asm.K
    phiK = np.sum(modes.shapes * (K @ modes.shapes), axis=0)
    d_eps = system.eps_rate(Vq)
    if modes.shapes.shape[0] == modes.shapes.shape[1]:  # every mode kept: a basis, so a solve (LU, not SVD)
        eta = np.linalg.solve(modes.shapes, d_eps)
    else:
        eta = np.linalg.lstsq(modes.shapes, d_eps, rcond=None)[0]
    share = np.abs(eta) ** 2 * phiK[:, None]
    share = share / np.maximum(share.sum(axis=0, keepdims=True), 1e-300)
    return names, share


def participation_of(names, share_j) -> tuple[tuple[str, float], ...]:
    """The (mode, share) of one eigenvector above 5 %, the three largest."""
    return tuple((names[i], float(share_j[i])) for i in np.argsort(-share_j)[:3] if share_j[i] > 0.05)


# structural part |(q, q_dot)| of a unit eigenvector below which a root is the inflow's own lag: the HALE
# wing's structural roots have 0.1-1, its 120 inflow roots 1e-6 to 1e-2 (with lambda in m/s, strains ~1e-3)
INFLOW_ONLY = 0.05


def _ordinal(n: int) -> str:
    return f"{n}{'th' if 10 <= n % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(n % 10, 'th')}"


def sweep(case: Case, speeds, about: str = "undeformed", build=None, static_solver=None) -> FlutterResult:
    """Aeroelastic roots over a speed sweep; flutter where an oscillatory root crosses into Re s > 0."""
    from . import solvers
    from . import structure as stc

    out = []
    q = None
    for U in speeds:
        c = dataclasses.replace(case, aero=dataclasses.replace(case.aero, speed=float(U)))
        system, _, _ = solvers.build_system(c) if build is None else build(c)
        if about == "deformed":
            st = solvers.static(system, c.static, q0=q)
            q = st.q
        else:
            q = np.zeros(system.nq)
        k = stc.kinematics(system.asm, system.eps(q))
        ref = stc.kinematics(system.asm, system.asm.eps0)
        tip = system.asm.tip_node(case.tip_member)
        s, labels, parts = roots_and_labels(system, q)
        out.append(Roots(float(U), s, k.p[tip] - ref.p[tip], labels, parts))
    return _crossings(tuple(out))


# A root is unstable when it grows faster than this fraction of its own frequency: damping ratio
# zeta = -Re s / |s| below -NOISE_DAMPING_RATIO (oscillatory roots); real roots when Re s is above
# round-off.  Why 1e-4 (docs/numerics.md, "Flutter"): about the undeformed shape at a root pitch the
# undamped edge and torsion roots drift to zeta ~ -1e-5 (weak couplings through the steady lift of a
# state that is not an equilibrium; the same with any difference step), and the difference-linearized
# high modes (extension, ~300 Hz to kHz) to |zeta| ~ 1e-5 of round-off, while real flutter passes
# zeta = -5e-3 within 0.3 m/s of its crossing.  A growth of 1e-4 of the frequency doubles an amplitude
# in 1100 cycles, below any structural damping a wing has (1e-3 to 1e-2) and below what the time
# integrator dissipates at the step sizes in use: no simulation could see it.
NOISE_DAMPING_RATIO = 1e-4
OSCILLATORY = 1e-3  # rad/s: |Im s| above this is an oscillatory root
REPORT_BAND_HZ = 50.0  # the report's root table lists the least-damped roots below this, the rest apart


def margin(s: np.ndarray) -> np.ndarray:
    """How far each root is past the stability rule (> 0: unstable)."""
    s = np.asarray(s)
    osc = np.abs(s.imag) > OSCILLATORY
    return np.where(osc, s.real - NOISE_DAMPING_RATIO * np.abs(s), s.real - (1e-7 * np.abs(s) + 1e-9))


def unstable(s: np.ndarray) -> np.ndarray:
    """Mask of the unstable roots (every frequency: nothing is left out of the search)."""
    return margin(s) > 0


def _interpolate(a: Roots, b: Roots, sa: complex, sb: complex):
    """Speed and frequency where the root going from sa (at a) to sb (at b) crosses Re s = 0 (linear
    interpolation; where sa already has Re s >= 0 inside the noise band, where it leaves the band)."""
    fa, fb = (sa.real, sb.real) if (sa.real < 0) != (sb.real < 0) else (margin(sa), margin(sb))
    w = 0.0 if fa == fb else float(np.clip(fa / (fa - fb), 0.0, 1.0))
    return (a.speed + w * (b.speed - a.speed),
            (abs(sa.imag) + w * (abs(sb.imag) - abs(sa.imag))) / (2 * np.pi))


def _label(r: Roots, j: int) -> str:
    return r.labels[j] if r.labels else ""


def _between(a: Roots, b: Roots) -> list[Crossing]:
    """Every root that changes side of the rule between speeds a and b, matched to its nearest root at the
    other speed."""
    out = []
    for src, dst, destab in ((b, a, True), (a, b, False)):
        s = src.eigenvalues
        for j in np.flatnonzero(unstable(s) & (s.imag >= -OSCILLATORY)):
            k = int(np.argmin(np.abs(dst.eigenvalues - s[j])))
            if unstable(dst.eigenvalues[k:k + 1])[0]:
                continue
            osc = abs(s[j].imag) > OSCILLATORY
            sa, sb = (dst.eigenvalues[k], s[j]) if destab else (s[j], dst.eigenvalues[k])
            U, f = _interpolate(a, b, sa, sb)
            out.append(Crossing("flutter" if osc else "divergence", U, f if osc else 0.0, _label(src, j),
                                (a.speed, b.speed), destab, src.participation[j] if src.participation else ()))
    return sorted(out, key=lambda c: c.speed)


def _crossings(sw: tuple[Roots, ...]) -> FlutterResult:
    crossings = [c for a, b in zip(sw, sw[1:]) for c in _between(a, b)]
    start = ()
    if sw:
        s0 = sw[0].eigenvalues
        idx = np.flatnonzero(unstable(s0) & (s0.imag >= -OSCILLATORY))
        start = tuple((complex(s0[j]), _label(sw[0], j)) for j in idx)
    osc_start = any(abs(z.imag) > OSCILLATORY for z, _ in start)
    real_start = any(abs(z.imag) <= OSCILLATORY for z, _ in start)
    first = {}
    for c in crossings:
        if c.destabilizing and c.kind not in first:
            first[c.kind] = c
    fl = None if osc_start else first.get("flutter")
    dv = None if real_start else first.get("divergence")
    return FlutterResult(
        flutter_speed=None if fl is None else fl.speed, flutter_frequency_hz=None if fl is None else fl.frequency_hz,
        divergence_speed=None if dv is None else dv.speed, sweep=sw, crossings=tuple(crossings),
        unstable_at_start=start, flutter_mode=None if fl is None else fl.mode,
        divergence_mode=None if dv is None else dv.mode, noise_damping_ratio=NOISE_DAMPING_RATIO)


def _root_dict(z: complex, label: str) -> dict:
    return {"real": float(z.real), "imag": float(z.imag), "frequency_hz": float(abs(z.imag) / (2 * np.pi)),
            "damping_ratio": float(-z.real / abs(z)) if abs(z) > 0 else 0.0, "mode": label,
            "unstable": bool(unstable(np.array([z]))[0])}


def report(res: FlutterResult, table: int = 12) -> dict:
    """The result as plain JSON types: the speeds and modes, every crossing, and per speed the `table`
    least-damped roots below REPORT_BAND_HZ and, apart, every root above it (count and list)."""
    sweep = []
    for r in res.sweep:
        s = r.eigenvalues
        labels = r.labels or ("",) * len(s)
        up = np.flatnonzero(s.imag >= 0)
        band = up[np.abs(s[up]) < 2 * np.pi * REPORT_BAND_HZ]
        above = up[np.abs(s[up]) >= 2 * np.pi * REPORT_BAND_HZ]
        band = band[np.argsort(-s[band].real)][:table]
        above = above[np.argsort(np.abs(s[above]))]
        sweep.append({"speed_m_s": r.speed, "tip_displacement": [float(v) for v in r.tip_displacement],
                      "roots": [_root_dict(s[j], labels[j]) for j in band],
                      "unstable_roots": int(np.count_nonzero(unstable(s[up]))),
                      "above_cutoff": {"cutoff_hz": REPORT_BAND_HZ, "count": int(above.size),
                                       "unstable": int(np.count_nonzero(unstable(s[above]))),
                                       "roots": [_root_dict(s[j], labels[j]) for j in above]}})
    return {
        "flutter_speed_m_s": res.flutter_speed, "flutter_frequency_hz": res.flutter_frequency_hz,
        "flutter_mode": res.flutter_mode, "divergence_speed_m_s": res.divergence_speed,
        "divergence_mode": res.divergence_mode,
        "stability_rule": {"noise_damping_ratio": res.noise_damping_ratio,
                           "unstable_if": "oscillatory: -Re s/|s| < -noise_damping_ratio; real: Re s > 1e-7 |s| + 1e-9"},
        "crossings": [{"kind": c.kind, "speed_m_s": c.speed, "frequency_hz": c.frequency_hz, "mode": c.mode,
                       "between_m_s": list(c.between), "destabilizing": c.destabilizing,
                       "participation": [{"mode": m, "share": w} for m, w in c.participation]}
                      for c in res.crossings],
        "unstable_at_start": [_root_dict(z, lab) for z, lab in res.unstable_at_start],
        "sweep": sweep,
    }
