"""Static, modal and transient solutions: pure functions over typed inputs.

The CLI, the ROS nodes and the tests all call these; none of them owns a time loop
other than `simulate`, which is a generator-backed loop over `integrators.step`.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np
import scipy.linalg as sla

from . import modal as mdl
from . import structure as stc
from .integrators import generalized_alpha as ga
from .model import Case, ModalSettings, StaticSettings
from .system import BeamSystem, Pose


class SolverError(RuntimeError):
    """A solution that did not converge; carries where it stopped."""

    def __init__(self, message: str, step: int | None = None, residual: float | None = None):
        super().__init__(message)
        self.step = step
        self.residual = residual


@dataclass(frozen=True)
class StaticResult:
    q: np.ndarray
    eps: np.ndarray
    kin: stc.Kinematics
    iterations: int
    residual: float


def static(system: BeamSystem, settings: StaticSettings = StaticSettings(), t: float = 0.0,
           q0: np.ndarray | None = None, inputs: dict | None = None) -> StaticResult:
    """Nonlinear static equilibrium K (eps - eps0) = R(eps) by Newton with load stepping.

    The stiffness is constant (paper II.G); the only configuration dependence is the
    loads' (follower loads, dead loads through the Jacobians, gravity, aero), so the
    tangent is K - dR/dq, with dR/dq by forward differences, refreshed when convergence
    slows ('full'), or K alone
    ('constant', the paper's constant-stiffness iteration).
    """
    if system.asm.free:
        raise SolverError("static solution needs a clamped structure (structure.boundary = clamped)")
    nq = system.nq
    q = np.zeros(nq) if q0 is None else np.asarray(q0, float).copy()
    zero = np.zeros(nq)
    u = np.zeros(system.nu)  # steady state: no body motion, no inflow
    pose = Pose()
    K = system.K_q
    total_it = 0
    res = 0.0

    def resid(qq, lam):
        return system.evaluate(qq, zero, u, pose, t, load_scale=lam, with_mass=False, dynamic=False,
                               inputs=inputs).f[:nq]

    for ls in range(1, settings.load_steps + 1):
        lam = ls / settings.load_steps
        r = resid(q, lam)
        scale = max(np.linalg.norm(K @ q), np.linalg.norm(r - K @ q), 1e-12)
        Kt = None
        prev = np.inf
        for it in range(1, settings.max_iterations + 1):
            total_it += 1
            rn = np.linalg.norm(r)
            if settings.tangent == "constant":
                Kt = K
            elif Kt is None or rn > 0.1 * prev:
                # the load stiffness is refreshed only when convergence slows down
                r0 = r
                Kt = np.empty((nq, nq))
                for j in range(nq):
                    d = 1e-7 * max(1.0, abs(q[j]))
                    e = np.zeros(nq)
                    e[j] = d
                    Kt[:, j] = (resid(q + e, lam) - r0) / d
            prev = rn
            dq = -np.linalg.solve(Kt, r)
            q = q + dq
            r = resid(q, lam)
            res = float(np.linalg.norm(r) / scale)
            if not np.isfinite(res):
                break
            if res < settings.tolerance:
                break
        else:
            raise SolverError(
                f"static Newton did not converge in load step {ls}/{settings.load_steps}: "
                f"relative residual {res:.3e}", step=ls, residual=res)
        if not np.isfinite(res):
            raise SolverError(f"static Newton diverged in load step {ls}/{settings.load_steps}", step=ls,
                              residual=res)
    eps = system.eps(q)
    return StaticResult(q=q, eps=eps, kin=stc.kinematics(system.asm, eps), iterations=total_it, residual=res)


def modes_of(case: Case, asm: stc.Assembly | None = None, about: str = "undeformed",
             count: int | None = None) -> mdl.Modes:
    asm = stc.assemble(case) if asm is None else asm
    eps_ref = None
    if about == "deformed":
        # the deformed state is the case's static (aeroelastic, when the case has aero) solution
        eps_ref = static(BeamSystem(asm, aero=_aero_model(case, asm)), case.static).eps
    return mdl.normal_modes(asm, eps_ref, count)


def _aero_model(case: Case, asm: stc.Assembly):
    if case.aero is None:
        return None
    from .aero.strips import AeroModel
    return AeroModel(asm, case.aero)


def build_system(case: Case, modes: int | None = None, about: str | None = None,
                 settings: ModalSettings | None = None, aero=None) -> tuple[BeamSystem, mdl.Modes | None, np.ndarray | None]:
    """FEM system (modes=None and no modal count in the case) or modal system with the chosen modes."""
    asm = stc.assemble(case)
    if aero is None:
        aero = _aero_model(case, asm)
    settings = case.modal if settings is None else settings
    about = settings.about if about is None else about
    count = modes if modes is not None else settings.count
    if count is None and not settings.indices:
        return BeamSystem(asm, aero=aero), None, None
    m = modes_of(case, asm, about)
    idx = mdl.select(m, settings, count)
    if count is not None and len(idx) < count:
        raise SolverError(f"the case has only {len(idx)} modes of the requested kind, {count} asked")
    return BeamSystem(asm, T=m.shapes[:, idx], aero=aero), m, idx


@dataclass
class TransientResult:
    t: list = field(default_factory=list)
    tip_position: list = field(default_factory=list)  # in G
    tip_displacement: list = field(default_factory=list)
    tip_velocity: list = field(default_factory=list)  # in G
    nodes: list = field(default_factory=list)  # (Nn, 3) in G per output
    body_velocity: list = field(default_factory=list)  # v of the B origin, in G
    body_position: list = field(default_factory=list)
    momentum: list = field(default_factory=list)  # total linear momentum in G
    energy: list = field(default_factory=list)  # kinetic + strain
    eps: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    steps: int = 0
    wall_time_s: float = 0.0
    error: str | None = None


def initial(system: BeamSystem, case: Case) -> ga.State:
    nq = system.nq
    q0 = np.zeros(nq)
    if case.transient.initial == "static" and not system.asm.free:
        q0 = static(system, case.static).q
    qd0 = np.zeros(nq)
    if case.transient.perturbation:
        # first mode about the start state, scaled to the asked vertical tip velocity
        m = mdl.normal_modes(system.asm, system.eps(q0), count=1)
        phi_q = system.q_of_eps(system.base + m.shapes[:, 0]) if system.T is not None else m.shapes[:, 0]
        k = stc.kinematics(system.asm, system.eps(q0), system.eps_rate(phi_q))
        tip = system.asm.tip_node(case.tip_member)
        vz = k.h_dot_rel.reshape(-1, 4, 3)[tip, 0, 2]
        qd0 = phi_q * (case.transient.perturbation / vz)
    beta0 = np.concatenate([case.body.velocity, case.body.angular_velocity]) if system.n_body else np.zeros(0)
    u0 = np.concatenate([beta0, np.zeros(system.n_inflow)])
    pose = Pose(zeta=np.asarray(case.body.orientation, float), P_B=np.asarray(case.body.position, float))
    return ga.initial_state(system, q0, qd0, u0, pose, 0.0)


def trajectory(system: BeamSystem, state: ga.State, dt: float, n_steps: int,
               params: ga.AlphaParams) -> Iterator[tuple[ga.State, ga.StepInfo]]:
    """Generator over steps; raises integrators.ConvergenceError where it stops."""
    from .aero.partitioned import PartitionedSystem, commit, step_inputs

    partitioned = isinstance(system, PartitionedSystem)
    for _ in range(n_steps):
        inputs = step_inputs(None, state.index + 1, dt) if partitioned else None
        state, info = ga.step(system, state, dt, params, inputs)
        if partitioned:
            commit(system, state.index, state.t)
        yield state, info


def outputs(system: BeamSystem, s: ga.State, tip_node: int, ev=None):
    """(evaluation, node positions in G, tip velocity in G) at a state; reuses `ev` when given."""
    if ev is None:
        ev = system.evaluate(s.q, s.qd, s.u, s.pose, s.t, with_mass=False)
    C = s.pose.C_GB
    nodes_G = s.pose.P_B + ev.kin.p @ C.T
    hd = ev.kin.h_dot_rel.reshape(-1, 4, 3)
    v_tip = hd[tip_node, 0]
    if system.n_body:
        v_tip = v_tip + s.u[0:3] + np.cross(s.u[3:6], ev.kin.p[tip_node])
    return ev, nodes_G, C @ v_tip


def simulate(case: Case, system: BeamSystem, duration: float | None = None, dt: float | None = None,
             progress: Callable[[float], None] | None = None, record_nodes: bool = True,
             on_step: Callable[[ga.State, ga.StepInfo | None], None] | None = None) -> TransientResult:
    """The transient loop.  `on_step(state, info)` sees every state (info None for the initial one),
    e.g. to write it to a bag; an exception it raises stops the run."""
    tr = case.transient
    duration = tr.duration if duration is None else duration
    dt = tr.dt if dt is None else dt
    params = ga.AlphaParams.of(tr)
    n_steps = int(round(duration / dt))
    res = TransientResult()
    wall0 = _time.perf_counter()
    tip = system.asm.tip_node(case.tip_member)
    ref = stc.kinematics(system.asm, system.asm.eps0).p[tip]

    def record(s: ga.State, iters: int, ev=None):
        ev, nodes_G, v_tip = outputs(system, s, tip, ev)
        res.t.append(s.t)
        res.tip_position.append(nodes_G[tip])
        res.tip_displacement.append(nodes_G[tip] - (s.pose.P_B + s.pose.C_GB @ ref))
        res.tip_velocity.append(v_tip)
        if record_nodes:
            res.nodes.append(nodes_G)
        res.eps.append(ev.eps)
        res.iterations.append(iters)
        res.energy.append(system.kinetic_energy(ev, s.u) + system.strain_energy(ev.eps))
        if system.n_body:
            res.body_velocity.append(s.pose.C_GB @ s.u[0:3])
            res.body_position.append(s.pose.P_B.copy())
            res.momentum.append(system.linear_momentum_G(ev, s.u, s.pose))

    s = initial(system, case)
    record(s, 0)
    if on_step is not None:
        on_step(s, None)
    try:
        for s, info in trajectory(system, s, dt, n_steps, params):
            res.steps += 1
            if s.index % tr.output_every == 0:
                record(s, info.iterations, info.evaluation)
            if on_step is not None:
                on_step(s, info)
            if progress is not None:
                progress(s.t / duration)
    except ga.ConvergenceError as e:
        res.error = str(e)
    res.wall_time_s = _time.perf_counter() - wall0
    return res
