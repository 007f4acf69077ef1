"""Partitioned aeroelastic coupling: the structure and the inflow states advanced by two owners.

The aero node owns the Peters inflow states lambda (Eq. 14); the solver owns the beam.
They exchange, at every Newton sub-iterate of a step, the strips' motion (solver -> aero)
and the strips' loads (aero -> solver) — a strong (Gauss-Seidel) coupling carried inside
the structural sub-iterations, not an extra loop around them:

  solver, iterate j of step n -> n+1:  accelerations x_j -> strip motion at t_{n+1}
  aero:   solves Eq. 14 for lambda_{n+1} exactly, with the same generalized-alpha recursion the
          monolithic step uses for first-order unknowns (lambda = lambda_pred + g' lambda_dot),
          and returns Eq. 13-16 loads at (motion, lambda_{n+1}), apparent mass included
  solver: residual of Eq. 10/21 with those loads; correction with an iteration matrix that
          carries the aero tangent with the inflow condensed out (S_qq - S_ql S_ll^-1 S_lq)

At convergence the pair satisfies exactly the monolithic step's equations (both residuals
vanish with the same discrete recursion), so the partitioned and the embedded solutions
agree to the sub-iteration tolerance, and the condensed tangent keeps the number of
exchanges per step that of the monolithic sub-iterations.  After every accepted step the
solver sends COMMIT (not answered): the last answered trial is final — the iterate the
solver accepts is the last one it evaluated (integrators.generalized_alpha).  The first
trial of step n+2 commits step n+1 as well, so a lost COMMIT costs nothing but the report.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Callable

import numpy as np

from .. import structure as stc
from ..integrators.generalized_alpha import AlphaParams
from ..system import BeamSystem, Evaluation, Pose
from .strips import AeroModel, StripMotion, tangent_blocks

STATIC, INITIAL, STEP, COMMIT = 0, 1, 2, 3


@dataclass(frozen=True)
class LoadRequest:
    """What the solver sends for one evaluation of the aerodynamics."""
    kind: int  # STATIC (steady loads, lambda = 0), INITIAL (state at `step`), STEP (trial of `step` from step - 1),
    # COMMIT (the last trial of `step` is final; motion may be None)
    step: int
    t: float  # time of the motion, s
    dt: float  # step size (STEP only)
    motion: StripMotion
    C_BG: np.ndarray  # (3, 3) attitude of the body frame
    deflections: dict | None = None  # {surface: (delta, delta_dot)}
    wind: np.ndarray | None = None  # uniform wind in G, m/s (cases with aero.wind_input)


@dataclass(frozen=True)
class StripLoads:
    """What the aero side answers: per-span loads per strip, resolved in B."""
    force: np.ndarray  # (n, 3) N/m
    moment: np.ndarray  # (n, 3) N m/m


@dataclass(frozen=True)
class InflowState:
    step: int
    t: float
    lam: np.ndarray  # (n_strips * N,)
    lam_dot: np.ndarray
    a: np.ndarray  # generalized-alpha algorithmic rate of lambda


class CouplingError(RuntimeError):
    """The aero side cannot answer a request (no state to step from, or no reply in time)."""


def inflow_initial(model: AeroModel, req: LoadRequest, lam0: np.ndarray | None = None):
    """lambda_0 (zero by default) and lambda_dot_0 from Eq. 14 at the initial motion."""
    lam = np.zeros(model.n_states) if lam0 is None else np.asarray(lam0, float)
    ev = model.loads(req.motion, lam, req.t, req.C_BG, req.deflections, req.wind)
    lam_dot = _solve_rates(model, ev, np.zeros(model.n_states), 0.0)
    return InflowState(req.step, req.t, lam, lam_dot, lam_dot.copy()), ev


def _solve_rates(model: AeroModel, ev, lam_pred, gp: float) -> np.ndarray:
    """(A + g' y_dot/b) lambda_dot = -r(lambda_pred) per strip, r = (y_dot/b) lambda - c w_dot (Eq. 14);
    `ev` was evaluated at lambda_pred.  One batched solve over the strips."""
    N = model.N
    r = ev.inflow_residual.reshape(model.n_strips, N)
    S = model.A[None, :, :] + (gp * ev.ydot / model.b)[:, None, None] * np.eye(N)[None, :, :]
    return np.linalg.solve(S, -r[:, :, None])[:, :, 0].reshape(-1)


def inflow_trial(model: AeroModel, base: InflowState, req: LoadRequest, params: AlphaParams):
    """lambda at step `base.step + 1` for the strip motion of one solver iterate, by the recursion of
    integrators.generalized_alpha for first-order unknowns, and the loads there."""
    am, af, g, _ = params.coefficients
    h = req.dt
    gp = h * g * (1 - af) / (1 - am)
    lam_pred = base.lam + h * (1 - g) * base.a + h * g * (af * base.lam_dot - am * base.a) / (1 - am)
    ev = model.loads(req.motion, lam_pred, req.t, req.C_BG, req.deflections, req.wind)
    lam_dot = _solve_rates(model, ev, lam_pred, gp)
    lam = lam_pred + gp * lam_dot
    a = ((1 - af) * lam_dot + af * base.lam_dot - am * base.a) / (1 - am)
    ev = model.loads(req.motion, lam, req.t, req.C_BG, req.deflections, req.wind)
    return InflowState(req.step, req.t, lam, lam_dot, a), ev


class InflowServer:
    """The aero side's protocol: answers requests, keeps the committed state and the latest trial.
    Pure apart from those two states (the aero node wraps it; tests call it in-process)."""

    def __init__(self, model: AeroModel, params: AlphaParams):
        self.model = model
        self.params = params
        self.committed: InflowState | None = None
        self.trial: InflowState | None = None
        self.last_evaluation = None  # AeroEvaluation of the last answer, for aero/state

    def __call__(self, req: LoadRequest) -> StripLoads | None:
        m = self.model
        if req.kind == COMMIT:
            if self.trial is not None and self.trial.step == req.step:
                self.committed, self.trial = self.trial, None
                return None
            if self.committed is not None and self.committed.step == req.step:
                return None
            raise CouplingError(f"commit of step {req.step}, but no trial of it was answered")
        if req.kind == STATIC:
            ev = m.loads(req.motion, np.zeros(m.n_states), req.t, req.C_BG, req.deflections, req.wind)
        elif req.kind == INITIAL:
            self.committed, ev = inflow_initial(m, req)
            self.trial = None
        elif req.kind == STEP:
            if self.trial is not None and self.trial.step == req.step - 1:
                self.committed, self.trial = self.trial, None
            if self.committed is None or self.committed.step != req.step - 1:
                have = "none" if self.committed is None else f"step {self.committed.step}"
                raise CouplingError(f"no inflow state at step {req.step - 1} to advance from (have {have})")
            self.trial, ev = inflow_trial(m, self.committed, req, self.params)
        else:
            raise CouplingError(f"unknown request kind {req.kind}")
        self.last_evaluation = ev
        return StripLoads(ev.strip_forces, ev.strip_moments)

    @property
    def latest(self) -> InflowState | None:
        return self.trial if self.trial is not None else self.committed


def commit(system, step: int, t: float) -> None:
    """Tell a partitioned system's aero side that step `step` (at time t) is accepted; no-op otherwise."""
    if isinstance(system, PartitionedSystem):
        system.provider(LoadRequest(COMMIT, step, t, 0.0, None, np.eye(3)))


@dataclass(frozen=True)
class Exchange:
    """Where a step stands in the protocol; passed to `evaluate` in `inputs["coupling"]`."""
    kind: int
    step: int
    dt: float = 0.0


@dataclass(frozen=True)
class CoupledEvaluation(Evaluation):
    """An Evaluation whose aerodynamic loads come from the provider, at every residual."""
    exchange: Exchange | None = None
    deflections: dict | None = None
    wind: np.ndarray | None = None

    def residual(self, x: np.ndarray) -> np.ndarray:
        psys: PartitionedSystem = self.system
        base = psys.structure
        nq, nb = base.nq, base.n_body
        r = Evaluation.residual(self, x)
        ex = self.exchange or Exchange(INITIAL, 0)
        acc = self.h_acc0 + self.kin.h_rates(base.eps_rate(x[:nq]), x[nq:nq + nb] if nb else None)
        motion = psys.model.strip_motion(self.kin, self.beta, acc)
        loads = psys.provider(LoadRequest(ex.kind, ex.step, self.t, ex.dt, motion, self.C_BG, self.deflections,
                                          self.wind))
        Q, QB = stc.node_loads_generalized(self.kin, psys.model._lump(loads.force), psys.model._lump(loads.moment))
        return r - base.stack(base.project(Q), QB, np.zeros(0))


@dataclass(frozen=True)
class PartitionedSystem:
    """The structure (a BeamSystem without aerodynamics) coupled to aero loads from `provider`.
    `model` is the solver's copy of the strip geometry: it packs the motion, lumps the loads and
    forms the condensed aero tangent; it holds no inflow state."""
    structure: BeamSystem
    model: AeroModel
    provider: Callable[[LoadRequest], StripLoads]

    def __getattr__(self, name):
        # everything that is not about the aerodynamics is the structure's
        return getattr(self.structure, name)

    @property
    def n_inflow(self) -> int:
        return 0

    @property
    def nu(self) -> int:
        return self.structure.n_body

    def evaluate(self, q, qd, u, pose: Pose, t: float, load_scale: float = 1.0, with_mass: bool = True,
                 dynamic: bool = True, inputs: dict | None = None):
        base = self.structure
        ev = base.evaluate(q, qd, u, pose, t, load_scale, with_mass, dynamic, inputs)
        defl = None if inputs is None else inputs.get("deflections")
        wind = None if inputs is None else inputs.get("wind")
        if not dynamic:
            # steady loads at lambda = 0 belong in f (the static solver reads f only)
            motion = self.model.strip_motion(ev.kin, ev.beta, None, dynamic=False)
            loads = self.provider(LoadRequest(STATIC, 0, t, 0.0, motion, ev.C_BG, defl, wind))
            Q, QB = stc.node_loads_generalized(ev.kin, self.model._lump(loads.force),
                                               self.model._lump(loads.moment))
            f = ev.f - base.stack(base.project(Q), QB, np.zeros(0))
            return _copy(ev, Evaluation, f=f, system=self)
        ex = None if inputs is None else inputs.get("coupling")
        return _copy(ev, CoupledEvaluation, system=self, exchange=ex, deflections=defl, wind=wind)

    def iteration_matrix(self, ev, gp: float, bp: float) -> np.ndarray:
        """Structural M + g'C + b'K plus the aero tangent with the inflow eliminated (Schur complement),
        which is what d r / d x is when the aero side solves Eq. 14 exactly for every iterate."""
        base = self.structure
        nq, nb = base.nq, base.n_body
        S = np.zeros((nq + nb, nq + nb))
        S[:, :] = ev.M
        S[:nq, :nq] += gp * base.C_q + bp * base.K_q
        m = self.model
        aev = m.evaluate(ev.kin, ev.beta, np.zeros(m.n_states), ev.t, ev.C_BG, None, dynamic=True,
                         deflections=getattr(ev, "deflections", None), wind=getattr(ev, "wind", None))
        S_qq, S_ql, S_lq = tangent_blocks(m, aev, ev.kin, base.T, gp)
        S_ll = m.inflow_tangent(aev, gp)
        S[:nq, :nq] += S_qq - S_ql @ np.linalg.solve(S_ll, S_lq)
        return S


def _copy(ev: Evaluation, cls, **changes):
    kw = {f.name: getattr(ev, f.name) for f in fields(Evaluation)}
    kw.update(changes)
    return cls(**kw)


def step_inputs(inputs: dict | None, step: int, dt: float) -> dict:
    """The inputs of a step with the coupling's place in the protocol added."""
    out = dict(inputs or {})
    out["coupling"] = Exchange(STEP, step, dt)
    return out


def in_process(system: BeamSystem, params: AlphaParams) -> tuple[PartitionedSystem, InflowServer]:
    """The partitioned system with its aero side in this process: what an aero node computes, without
    a graph (offline runs reproduce a node-mode launch with it)."""
    server = InflowServer(system.aero, params)
    return partition(system, server), server


def partition(system: BeamSystem, provider: Callable[[LoadRequest], StripLoads]) -> PartitionedSystem:
    """The same system with its aerodynamics answered by `provider` (e.g. an aero node)."""
    if system.aero is None:
        raise ValueError("the system has no aerodynamic model to partition")
    if system.n_body:
        raise NotImplementedError("aerodynamics on a free-flying structure comes with the flight issue")
    return PartitionedSystem(replace(system, aero=None), system.aero, provider)
