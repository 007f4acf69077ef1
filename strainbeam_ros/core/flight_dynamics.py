"""Flight dynamics of the free aircraft about its trim: the linear model and its labelled roots.

`linearize_trim(case, res)` linearizes the equations of motion (Eq. 10, 17, 21; `flutter.linearize`,
the one linearization of the code) about the steady level flight `res` of `core.trim`: strains
q = q*, q_dot = 0, body velocities v_B = v_B*, omega_B = 0, inflow lambda = 0, orientation zeta*, with
the trim's elevator and thrust.  The result is the state-space model of the perturbations

    y_dot = A y + B c,    y = (q, q_dot, v_B, omega_B, lambda, phi),   c = (delta_e, T)

(A = E^-1 F, B = E^-1 G of the pencil E y_dot = F y + G c), in SI units and the body frame B of the
case: B_x along the right wing, B_y forward, B_z up.  So

* pitch: theta = phi_x, nose up positive, rad (rotation about B_x = G_x); pitch rate omega_B,x, rad/s;
* bank: phi_y, right wing down positive (about the flight direction G_y); roll rate omega_B,y;
* heading: phi_z about G_z, nose left positive; yaw rate omega_B,z (nose left positive);
* v_B = (side, forward, up) velocity in B, m/s;
* c: delta_e, rad, trailing edge down positive on both tail halves (core.trim's elevator), and the
  total thrust T, N, shared equally by the engines.  The elevator's rate (delta_dot) is taken as 0
  in B: a controller that moves it fast adds the apparent-mass terms of Eq. 13's flap rate, not here.

`FlightModel.pitch` and `.pitch_rate` are the indices of theta and omega_B,x in y; `.index(name)` any
other by its name in `.state_names`.  `quasi_static(model, keep)` residualizes it onto a few named states
(e.g. LONGITUDINAL: v_y, v_z, omega_x, pitch) for a small model.  `roots(model)` gives every eigenvalue labelled: the flight-dynamic
roots (phugoid, short period, Dutch roll, roll subsidence, spiral, heading) by the rigid-body content of
their eigenvectors, the aeroelastic ones by their dominant normal mode (as `flutter.roots_and_labels`),
and the inflow's own lags.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from . import flutter
from .model import Case
from .system import BeamSystem, Pose
from .trim import TrimResult, controls, trimmed_case

INPUT_NAMES = ("elevator", "thrust")
BODY_NAMES = ("v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z")
ANGLE_NAMES = ("pitch", "bank", "heading")
LONGITUDINAL = ("v_y", "v_z", "omega_x", "pitch")  # in the symmetry plane of the aircraft
LATERAL = ("v_x", "omega_y", "omega_z", "bank", "heading")


@dataclass(frozen=True)
class FlightModel:
    """y_dot = A y + B c about the trim (module docstring for the states, inputs, units and frames)."""

    A: np.ndarray  # (n, n)
    B: np.ndarray  # (n, 2): columns elevator (rad), thrust (N)
    state_names: tuple[str, ...]  # "q3", "q_dot3", "v_x" ... "omega_z", "lambda7", "pitch", "bank", "heading"
    input_names: tuple[str, ...]  # INPUT_NAMES
    pitch: int  # index of theta in y
    pitch_rate: int  # index of omega_B,x in y
    trim: TrimResult
    system: BeamSystem  # the system linearized (the trimmed case, full finite-element strains)
    E: np.ndarray  # the pencil E y_dot = F y + G c (flutter.linearize)
    F: np.ndarray
    G: np.ndarray
    mass: np.ndarray  # (nq + 6)^2 generalized mass at the trim (Eq. 11): the kinetic energy of (q_dot, beta)

    @property
    def nq(self) -> int:
        return self.system.nq

    @property
    def n_inflow(self) -> int:
        return self.system.n_inflow

    @property
    def speed(self) -> float:
        return self.trim.speed

    def index(self, name: str) -> int:
        return self.state_names.index(name)

    @property
    def body(self) -> slice:
        """(v_B, omega_B) in y."""
        return slice(2 * self.nq, 2 * self.nq + 6)

    @property
    def angles(self) -> slice:
        """(pitch, bank, heading) in y."""
        n = self.A.shape[0]
        return slice(n - 3, n)


def state_names(nq: int, n_inflow: int) -> tuple[str, ...]:
    return (tuple(f"q{i}" for i in range(nq)) + tuple(f"q_dot{i}" for i in range(nq)) + BODY_NAMES
            + tuple(f"lambda{i}" for i in range(n_inflow)) + ANGLE_NAMES)


def linearize_trim(case: Case, res: TrimResult, *, rigid: bool = False, step: float = 1e-6) -> FlightModel:
    """The linear model about the trim `res` of `case` (core.trim.trim(case, ..., rigid=rigid): pass the
    same `rigid`).  Full finite-element strains, as the trim solves them."""
    from .solvers import build_system

    flying = trimmed_case(case, res, rigid=rigid)
    flying = replace(flying, modal=replace(flying.modal, count=None, indices=()))
    system, _, _ = build_system(flying)
    if not system.n_body:
        raise ValueError("flight dynamics needs a free-flying structure (structure.boundary: free)")
    ctl = controls(flying, system.asm)
    n_eng = len(ctl.engines)

    def inputs_of(c):
        delta, T = c
        return {"deflections": {n: (s * delta, 0.0) for n, s in ctl.elevator},
                "point_forces": {pl: (T / n_eng) * d for pl, _, d in ctl.engines}}

    pose = Pose(zeta=np.asarray(res.zeta, float))
    u0 = np.concatenate([res.v_B, np.zeros(3), np.zeros(system.n_inflow)])
    q0 = np.asarray(res.q, float)
    E, F, G = flutter.linearize(system, q0, step=step, u0=u0, pose=pose,
                                controls=(inputs_of, np.array([res.elevator, res.thrust])))
    lu = sla.lu_factor(E)
    A = sla.lu_solve(lu, F)
    Bm = sla.lu_solve(lu, G)
    ev = system.evaluate(q0, np.zeros(system.nq), u0, pose, 0.0, with_mass=True, inputs=inputs_of((res.elevator, res.thrust)))
    names = state_names(system.nq, system.n_inflow)
    return FlightModel(A=A, B=Bm, state_names=names, input_names=INPUT_NAMES, pitch=names.index("pitch"),
                       pitch_rate=names.index("omega_x"), trim=res, system=system, E=E, F=F, G=G,
                       mass=np.asarray(ev.M))


def quasi_static(model: FlightModel, keep=LONGITUDINAL) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the states named in `keep` with every other state following quasi-statically (its rate
    zero: residualization): the rigid aircraft's flight dynamics with quasi-steady strips, or a small
    model for a controller's first design.  The columns of B are the model's inputs."""
    A, B = model.A, model.B
    k = [model.index(n) for n in keep]
    r = [i for i in range(A.shape[0]) if i not in set(k)]
    X = np.linalg.solve(A[np.ix_(r, r)], np.hstack([A[np.ix_(r, k)], B[r]]))
    return A[np.ix_(k, k)] - A[np.ix_(k, r)] @ X[:, :len(k)], B[k] - A[np.ix_(k, r)] @ X[:, len(k):]


@dataclass(frozen=True)
class FlightRoot:
    s: complex  # rad/s
    label: str  # "phugoid", "short period", "Dutch roll", "roll subsidence", "spiral", "heading",
    #             "longitudinal" / "lateral" (other rigid-body roots), a normal mode ("1st flat bending"), "inflow"
    kind: str  # "flight" | "aeroelastic" | "inflow"
    rigid_share: float  # of the eigenvector's kinetic energy (beta against q_dot), 1 for a zero root
    longitudinal: float  # share of the rigid-body content in the symmetry plane (v_y, v_z, pitch)
    participation: tuple[tuple[str, float], ...] = ()  # (normal mode, strain-energy share) above 5 %, of the
    #                                                     strain part (a flight root's quasi-static bending)

    @property
    def frequency_hz(self) -> float:
        return abs(self.s.imag) / (2 * np.pi)

    @property
    def damping_ratio(self) -> float:
        return float(-self.s.real / abs(self.s)) if abs(self.s) > 0 else 0.0


# |s| below this (rad/s) is a zero root: the heading (gravity does not see it), to the round-off of the
# difference linearization (1e-9 to 1e-7 on the HALE)
ZERO_ROOT = 1e-5
# rigid-body share of the kinetic energy above which a root is a flight-dynamic one: a purely elastic
# motion of a free structure carries at most half of its energy in the body's reaction (the Schur
# complement of the mass matrix is positive), a rigid-body motion with quasi-static bending nearly all
FLIGHT = 0.5


def roots(model: FlightModel) -> tuple[FlightRoot, ...]:
    """Every eigenvalue of A, labelled (module docstring); conjugates get the same label, the list is in
    ascending |s|."""
    s, V = sla.eig(model.A)
    order = np.argsort(np.abs(s), kind="stable")
    s, V = s[order], V[:, order]
    nq, nl = model.nq, model.n_inflow
    U = model.speed
    Vq, Vqd = V[:nq], V[nq:2 * nq]
    beta = V[model.body]
    phi = V[model.angles]
    Mqq, Mbb = model.mass[:nq, :nq], model.mass[nq:, nq:]
    # the quadratic forms v_k^H M v_k of every column by one BLAS product (a three-operand einsum loops in C
    # without BLAS: 8 ms a call on the aircraft, a third of the labelling)
    ke_e = np.real(np.sum(Vqd.conj() * (Mqq @ Vqd), axis=0))
    ke_b = np.real(np.sum(beta.conj() * (Mbb @ beta), axis=0))
    zero = np.abs(s) < ZERO_ROOT
    rigid = np.where(zero, 1.0, ke_b / np.maximum(ke_b + ke_e, 1e-300))
    # inflow: the structure and body hardly move (angles as the velocities they tilt, U phi)
    lam = V[2 * nq + 6:2 * nq + 6 + nl]
    mv = np.linalg.norm(np.vstack([Vq, Vqd, beta, U * phi]), axis=0)
    moving = mv / np.maximum(np.hypot(mv, np.linalg.norm(lam, axis=0)), 1e-300)
    # symmetry plane: forward and vertical velocity and pitch; lateral: side velocity, bank and heading
    lon = np.abs(beta[1]) ** 2 + np.abs(beta[2]) ** 2 + U * U * np.abs(phi[0]) ** 2
    lat = np.abs(beta[0]) ** 2 + U * U * (np.abs(phi[1]) ** 2 + np.abs(phi[2]) ** 2)
    lon_share = lon / np.maximum(lon + lat, 1e-300)
    names, share = flutter.mode_participation(model.system, model.trim.q, Vq)

    labels = [""] * s.size
    kinds = [""] * s.size
    upper = [j for j in range(s.size) if s[j].imag >= -flutter.OSCILLATORY]
    flight_lon, flight_lat = [], []
    for j in upper:
        if moving[j] < flutter.INFLOW_ONLY:
            labels[j], kinds[j] = "inflow", "inflow"
        elif rigid[j] > FLIGHT:
            kinds[j] = "flight"
            (flight_lon if lon_share[j] >= 0.5 else flight_lat).append(j)
        else:
            labels[j], kinds[j] = names[int(np.argmax(share[:, j]))], "aeroelastic"

    def dof(j):
        return 2 if abs(s[j].imag) > flutter.OSCILLATORY else 1

    # longitudinal: the phugoid the slowest pair, oscillatory or two real roots (a slow flying wing's
    # phugoid splits into a real pair slower than the first oscillatory root, which is then the inflow's
    # lag coupled with heave); the short period the oscillatory pair above it with the most angle of attack (relative to
    # the speed's and the pitch's share, times the rigid-body share: a heave-pitch motion at nearly
    # constant speed), or the two real roots with the most where none oscillates; the rest, rigid-body
    # motion coupled with bending or the inflow's lags
    e_V = np.asarray(model.trim.v_B, float) / U
    e_n = np.array([0.0, -e_V[2], e_V[1]])  # normal to the flight path in the symmetry plane, up
    dV, dn = np.abs(e_V @ beta[:3]) / U, np.abs(e_n @ beta[:3]) / U
    alpha = rigid * dn / np.maximum(np.maximum(np.maximum(dV, dn), np.abs(phi[0])), 1e-300)
    for j in flight_lon:
        labels[j] = "longitudinal"
    osc = [j for j in flight_lon if dof(j) == 2]
    real = [j for j in flight_lon if dof(j) == 1]
    phugoid = osc[:1] if osc and (len(real) < 2 or abs(s[osc[0]]) < abs(s[real[1]])) else real[:2]
    for j in phugoid:
        labels[j] = "phugoid"
    slowest = max((abs(s[k]) for k in phugoid), default=0.0)
    above = [j for j in flight_lon if j not in phugoid and abs(s[j]) > slowest]
    above_osc = [j for j in above if dof(j) == 2]
    short = (sorted(above_osc, key=lambda j: -alpha[j])[:1] if above_osc
             else sorted(above, key=lambda j: -alpha[j])[:2])
    for j in short:
        labels[j] = "short period"
    # lateral: the zero root the heading, the oscillatory pair the Dutch roll, of the real roots the
    # fastest the roll subsidence and the slowest the spiral
    lat_real = [j for j in flight_lat if dof(j) == 1 and not zero[j]]
    lat_osc = [j for j in flight_lat if dof(j) == 2]
    for j in flight_lat:
        labels[j] = "heading" if zero[j] else "lateral"
    if lat_osc:
        labels[lat_osc[0]] = "Dutch roll"
    if lat_real:
        labels[lat_real[-1]] = "roll subsidence"
        if len(lat_real) > 1:
            labels[lat_real[0]] = "spiral"
    # the conjugates
    for j in range(s.size):
        if not labels[j]:
            k = int(np.argmin(np.abs(s - np.conj(s[j])) + np.where(np.isin(np.arange(s.size), upper), 0.0, np.inf)))
            labels[j], kinds[j] = labels[k], kinds[k]
    return tuple(FlightRoot(complex(s[j]), labels[j], kinds[j], float(rigid[j]), float(lon_share[j]),
                            () if kinds[j] == "inflow" else flutter.participation_of(names, share[:, j]))
                 for j in range(s.size))


FLIGHT_MODES = ("phugoid", "short period", "Dutch roll", "roll subsidence", "spiral", "heading")


def flight_roots(rs) -> dict[str, FlightRoot]:
    """The classical modes among `rs` (upper half plane): {label: root}."""
    out = {}
    for r in rs:
        if r.label in FLIGHT_MODES and r.s.imag >= 0 and r.label not in out:
            out[r.label] = r
    return out


def root_dict(r: FlightRoot) -> dict:
    return {"real": r.s.real, "imag": r.s.imag, "frequency_hz": r.frequency_hz, "damping_ratio": r.damping_ratio,
            "mode": r.label, "kind": r.kind, "rigid_share": r.rigid_share, "longitudinal": r.longitudinal,
            "participation": [{"mode": m, "share": w} for m, w in r.participation],
            "unstable": bool(flutter.unstable(np.array([r.s]))[0])}
