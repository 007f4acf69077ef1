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

That costs a round trip per sub-iterate (scheme "exact").  The default scheme ("predicted")
needs one answer per step: the aero side answers with the loads AND their derivatives with
respect to the strip motion (d(force, moment)/d(motion) per strip, the exact inflow solve of
the step included, by forward differences, one compiled call over the strips), and the solver runs its
sub-iterations on those loads linearized about that motion (its kinematics stay nonlinear).
The COMMIT carries the accepted motion: the aero side advances lambda exactly there, reports
how far the linearized loads were from the exact ones at it (`linearization_error`, relative),
and answers the COMMIT with the linearization for the next step about a motion it
extrapolates (cubically) from the last four accepted ones, computed while the solver
publishes its outputs.  The solver uses it if the step's inputs are those of the commit and
the motion stays within `drift_tolerance` of it (first-order relative change of the loads
through the non-acceleration components; the loads are affine in the accelerations), and asks
for a linearization at its own iterate otherwise (LINEARIZE); a reported error above
`error_tolerance` halves `drift_tolerance` (the error goes as its square).  With a
linearization at hand the iteration matrix takes the aero tangent from it (J chained with the
motion's dependence on the accelerations: the aerodynamic stiffness the condensed tangent
leaves out included), so the sub-iterations converge faster to the same step.  Scheme "linearized": the
same without the predicted answer (a LINEARIZE at the first trial of every step).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Callable

import numpy as np

from .. import structure as stc
from ..integrators.generalized_alpha import AlphaParams
from ..system import BeamSystem, Evaluation, Pose

if TYPE_CHECKING:  # the strip model imports what aerodynamic cases need: only they pay for it
    from .strips import AeroModel, StripMotion

STATIC, INITIAL, STEP, COMMIT, LINEARIZE = 0, 1, 2, 3, 4
SCHEMES = ("predicted", "linearized", "exact")

# a strip's motion packed in one row: rotation (9, row-major), position, velocity, acceleration,
# angular velocity, angular acceleration (3 each) -- the order of strainbeam_msgs/StripMotion
MOTION_FIELDS = (("R", 9), ("p", 3), ("v", 3), ("acc", 3), ("omega", 3), ("omega_dot", 3))
MOTION_WIDTH = 24
# the coupling's linearization and prediction are built on strip motions of a clamped structure (no body
# velocity or attitude in the request): a free flyer's aerodynamics run in the solver's own process
FREE_FLIGHT_NODE = ("a free-flying structure's aerodynamics run in the solver's process (aero_mode embedded, "
                    "launch --aero embedded): the aero node serves clamped structures")
LOAD_WIDTH = 6  # force, moment
# the loads are affine in the accelerations: only the other components bound the linearization error
NONLINEAR_COLUMNS = np.r_[0:15, 18:21]
FD_STEP = 1e-7  # forward-difference step, relative to max(|component|, 1)
# B's position for the strip kernels: the partitioned coupling serves clamped wings only (FREE_FLIGHT_NODE),
# whose B stays at G's origin
_AT_G = np.zeros(3)
# the predicted linearization point: cubic extrapolation from the last four accepted motions (measured on
# the developed LCO against linear and quadratic: first-order load change r at the accepted motion
# p50 4.6e-3 / 6.0e-4 / 1.9e-4, linearization error p50 1.8e-6 / 2.2e-8 / 2.6e-9)
EXTRAPOLATION = (4.0, -6.0, 4.0, -1.0)
RELAX_AFTER, RELAX_ERROR = 100, 0.01  # LinearizedLoads: when a tightened drift guard doubles back


def pack_motion(m) -> np.ndarray:
    """StripMotion -> (n, 24)."""
    n = m.R.shape[0]
    return np.concatenate([np.reshape(getattr(m, f), (n, w)) for f, w in MOTION_FIELDS], axis=1)


def unpack_motion(a: np.ndarray):
    """(n, 24) -> StripMotion (the inverse of pack_motion)."""
    from .strips import StripMotion

    a = np.asarray(a, float)
    out, c = {}, 0
    for f, w in MOTION_FIELDS:
        out[f] = a[:, c:c + w].reshape(-1, 3, 3) if w == 9 else a[:, c:c + w]
        c += w
    return StripMotion(**out)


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
    predict: bool = False  # COMMIT with motion: answer with the linearization of step + 1


@dataclass(frozen=True)
class StripLoads:
    """What the aero side answers: per-span loads per strip, resolved in B.  A LINEARIZE answer (and
    a predicted one, answering a COMMIT) also carries d(force, moment)/d(motion) about `point`."""
    force: np.ndarray  # (n, 3) N/m
    moment: np.ndarray  # (n, 3) N m/m
    jacobian: np.ndarray | None = None  # (n, 6, 24): rows force, moment; columns as pack_motion
    point: np.ndarray | None = None  # (n, 24) the motion the loads and the jacobian are evaluated at
    step: int = -1  # the step the linearization is for
    t: float = math.nan  # its time
    linearization_error: float = math.nan  # of the last committed step (relative), NaN when unknown


class Pending:
    """An answer on its way (a predicted linearization): `wait()` returns it."""

    def __init__(self, wait: Callable[[], StripLoads | None]):
        self.wait = wait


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
    integrators.generalized_alpha for first-order unknowns, and the loads there (one compiled call,
    step.s3_aero.inflow_step)."""
    from ..step import s3_aero as k3

    am, af, g, _ = params.coefficients
    n, N = model.n_strips, model.N
    S = k3.allocate_strips(n, N)
    lam, lam_dot, a = np.empty((n, N)), np.empty((n, N)), np.empty((n, N))
    k3.inflow_step(model.kernel_arrays, model.kernel_inputs(req.t, req.deflections, req.wind),
                   np.ascontiguousarray(pack_motion(req.motion), float), base.lam.reshape(n, N),
                   base.lam_dot.reshape(n, N), base.a.reshape(n, N), np.array([req.dt, g, af, am]), float(req.t),
                   np.ascontiguousarray(req.C_BG, float), _AT_G, S, lam, lam_dot, a)
    return InflowState(req.step, req.t, lam.reshape(-1), lam_dot.reshape(-1), a.reshape(-1)), model.evaluation_of(S)


class InflowServer:
    """The aero side's protocol: answers requests, keeps the committed state and the latest trial.
    Pure apart from those states and the last accepted motions (the aero node wraps it; tests and
    offline runs call it in-process)."""

    def __init__(self, model: AeroModel, params: AlphaParams):
        self.model = model
        self.params = params
        self.committed: InflowState | None = None
        self.trial: InflowState | None = None
        self.last_evaluation = None  # AeroEvaluation of the committed (or last answered) state, for aero/state
        self.linearization_error = math.nan  # of the last committed step, relative
        self._lin = None  # (step, point, loads, jacobian) of the last linearization answered
        self._history: list = []  # (step, t, packed motion) of the last accepted motions

    def __call__(self, req: LoadRequest) -> StripLoads | None:
        m = self.model
        if req.kind == COMMIT:
            if req.motion is not None:
                return self._commit_motion(req)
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
            self._history = [(req.step, req.t, pack_motion(req.motion))]
            self._lin = None
            self._load_kernels(req)
        elif req.kind in (STEP, LINEARIZE):
            self._base(req)
            if req.kind == LINEARIZE:
                return self._linearize(req)
            self.trial, ev = inflow_trial(m, self.committed, req, self.params)
        else:
            raise CouplingError(f"unknown request kind {req.kind}")
        self.last_evaluation = ev
        return StripLoads(ev.strip_forces, ev.strip_moments)

    def _load_kernels(self, req):
        """Enter the compiled trial and linearization once at start-up, on the initial state into arrays of
        their own (nothing kept): the first paced step would otherwise wait 10-20 ms for numba to load them."""
        from ..step import s3_aero as k3

        m, b = self.model, self.committed
        n, N = m.n_strips, m.N
        am, af, g, _ = self.params.coefficients
        dt = req.dt if req.dt > 0 else 1e-3  # the initial request carries no step size; only the code is wanted
        nxt = replace(req, kind=STEP, step=b.step + 1, t=req.t + dt, dt=dt)
        inflow_trial(m, b, nxt, self.params)
        p0 = np.ascontiguousarray(pack_motion(req.motion), float)
        k3.inflow_linearization(m.kernel_arrays, m.kernel_inputs(nxt.t, req.deflections, req.wind), p0,
                                b.lam.reshape(n, N), b.lam_dot.reshape(n, N), b.a.reshape(n, N),
                                np.array([dt, g, af, am]), float(nxt.t), np.ascontiguousarray(req.C_BG, float),
                                _AT_G, FD_STEP, np.empty((n, LOAD_WIDTH)), np.empty((n, LOAD_WIDTH, MOTION_WIDTH)),
                                np.empty((n, N)), np.empty((n, N)), np.empty((n, N)))

    def _base(self, req):
        """The committed state a trial of `req.step` advances from."""
        if self.trial is not None and self.trial.step == req.step - 1:
            self.committed, self.trial = self.trial, None
        if self.committed is None or self.committed.step != req.step - 1:
            have = "none" if self.committed is None else f"step {self.committed.step}"
            raise CouplingError(f"no inflow state at step {req.step - 1} to advance from (have {have})")

    def _commit_motion(self, req):
        """The solver accepted `req.motion` for step `req.step`: lambda advanced exactly there."""
        if self.committed is not None and self.committed.step == req.step:
            return None  # committed already
        self._base(req)
        self.trial = None
        self.committed, ev = inflow_trial(self.model, self.committed, req, self.params)
        self.last_evaluation = ev
        point = pack_motion(req.motion)
        self.linearization_error = math.nan
        if self._lin is not None and self._lin[0] == req.step:
            _, p0, L0, J = self._lin
            exact = np.concatenate([ev.strip_forces, ev.strip_moments], axis=1)
            lin = L0 + np.einsum("kij,kj->ki", J, point - p0)
            self.linearization_error = float(np.max(np.abs(exact - lin)) / max(np.max(np.abs(exact)), 1e-300))
        self._history = [h for h in self._history if h[0] > req.step - len(EXTRAPOLATION)] + [(req.step, req.t, point)]
        if not req.predict:
            return None
        k = len(EXTRAPOLATION)
        steps = [h[0] for h in self._history[-k:]]
        if steps != list(range(req.step - k + 1, req.step + 1)) or not req.dt > 0:
            # not enough consecutive accepted motions yet: no prediction (the solver asks at its iterate)
            return StripLoads(np.zeros((0, 3)), np.zeros((0, 3)), linearization_error=self.linearization_error)
        # cubic extrapolation to the next step (newest accepted motion first)
        guess = sum(c * h[2] for c, h in zip(EXTRAPOLATION, reversed(self._history[-k:])))
        nxt = replace(req, kind=LINEARIZE, step=req.step + 1, t=req.t + req.dt, motion=unpack_motion(guess),
                      predict=False)
        return self._linearize(nxt)

    def _linearize(self, req) -> StripLoads:
        """Loads at req.motion (a trial of req.step from the committed state) and their derivatives with
        respect to the motion, the inflow's exact response included, in one compiled call
        (step.s3_aero.inflow_linearization: through each strip's six relative-motion scalars)."""
        from ..step import s3_aero as k3

        m = self.model
        n, N = m.n_strips, m.N
        p0 = np.ascontiguousarray(pack_motion(req.motion), float)
        b = self.committed
        am, af, g, _ = self.params.coefficients
        L0 = np.empty((n, LOAD_WIDTH))
        J = np.empty((n, LOAD_WIDTH, MOTION_WIDTH))
        lam, lam_dot, a = np.empty((n, N)), np.empty((n, N)), np.empty((n, N))
        k3.inflow_linearization(m.kernel_arrays, m.kernel_inputs(req.t, req.deflections, req.wind), p0,
                                b.lam.reshape(n, N), b.lam_dot.reshape(n, N), b.a.reshape(n, N),
                                np.array([req.dt, g, af, am]), float(req.t), np.ascontiguousarray(req.C_BG, float),
                                _AT_G, FD_STEP, L0, J, lam, lam_dot, a)
        self.trial = InflowState(req.step, req.t, lam.reshape(-1), lam_dot.reshape(-1), a.reshape(-1))
        self._lin = (req.step, p0, L0, J)
        return StripLoads(L0[:, :3], L0[:, 3:], J, p0, req.step, req.t, self.linearization_error)

    @property
    def latest(self) -> InflowState | None:
        return self.trial if self.trial is not None else self.committed


class LinearizedLoads:
    """The solver's side of the linearized schemes: a load provider (LoadRequest -> StripLoads) in
    front of the aero side's.  A STEP trial is answered from the step's linearization when there is
    one it may use (same step and time, the inputs it was made for, motion within drift_tolerance),
    else the aero side is asked for one at this motion (LINEARIZE); a COMMIT goes out with the
    motion of the step's last trial (the accepted one) and, in the predicted scheme, asks for the
    next step's linearization, collected at that step's first trial."""

    def __init__(self, provider: Callable, predict: bool = True, drift_tolerance: float = 3e-3,
                 error_tolerance: float = 1e-5):
        self.provider = provider
        self.predict = predict
        self.drift_tolerance = drift_tolerance
        # a reported linearization error above this (relative load) halves drift_tolerance: the error
        # goes as its square, so the guard adapts to a more nonlinear regime (gusts, large commands)
        self.error_tolerance = error_tolerance
        self.tightened = 0
        # ... and RELAX_AFTER reports in a row below RELAX_ERROR x error_tolerance double it back, up to where
        # it started: a doubling quadruples an error that small, which leaves it 25x below the tolerance.
        # Without it a passing gust left the guard tight for the rest of the run, every step asking for
        # several linearizations, until one needed more than the step allows
        self.initial_drift_tolerance = drift_tolerance
        self.relaxed = 0
        self._calm = 0
        self._lin: StripLoads | None = None
        self._inputs = None  # (deflections, wind) the linearization was made for
        self._pending = None  # answer to the last COMMIT (StripLoads, Pending or None)
        self._last: LoadRequest | None = None  # the last STEP trial
        self.linearizations = 0  # LINEARIZE requests (not predicted)
        self.predicted = 0  # steps that ran on a predicted linearization
        self.linearization_error = math.nan  # last reported by the aero side
        self.linearization_error_max = 0.0

    def __call__(self, req: LoadRequest):
        if req.kind == STEP:
            lin = self._usable(req)
            if lin is None:
                lin = self._ask(replace(req, kind=LINEARIZE), (req.deflections, req.wind))
                self.linearizations += 1
            elif self._last is None or self._last.step != req.step:
                self.predicted += 1
            self._last = req
            dm = pack_motion(req.motion) - lin.point
            L = np.concatenate([lin.force, lin.moment], axis=1) + np.einsum("kij,kj->ki", lin.jacobian, dm)
            return StripLoads(L[:, :3], L[:, 3:])
        if req.kind == COMMIT:
            last = self._last
            if last is not None and last.step == req.step and req.motion is None:
                req = replace(last, kind=COMMIT, predict=self.predict)
                self._inputs = (last.deflections, last.wind)
            self._lin, self._last = None, None
            self._pending = self.provider(req)
            return None
        self._lin, self._last, self._pending = None, None, None
        return self.provider(req)

    def for_step(self, step: int, t: float, deflections=None, wind=None) -> StripLoads | None:
        """The linearization a step may start from before any of its motion is known (the one answered to
        the last COMMIT), or None; for a solver that iterates on it itself (the compiled step)."""
        self._last = None
        lin = self._usable(LoadRequest(STEP, step, t, 0.0, None, np.eye(3), deflections, wind))
        if lin is not None:
            self.predicted += 1
        return lin

    def linearize(self, req: LoadRequest) -> StripLoads:
        """A linearization at the motion of `req` (a STEP trial), asked of the aero side."""
        self.linearizations += 1
        return self._ask(replace(req, kind=LINEARIZE), (req.deflections, req.wind))

    def accepted(self, req: LoadRequest) -> None:
        """The step's accepted trial (its motion is what the COMMIT carries)."""
        self._last = req

    def _ask(self, req, inputs) -> StripLoads:
        ans = self.provider(req)
        self._note(ans)
        self._lin, self._inputs = ans, inputs
        return ans

    def _note(self, ans):
        e = ans.linearization_error
        if not math.isnan(e):
            self.linearization_error = e
            self.linearization_error_max = max(self.linearization_error_max, e)
            if e > self.error_tolerance and self.drift_tolerance > 1e-6:
                self.drift_tolerance *= 0.5
                self.tightened += 1
                self._calm = 0
            elif e < RELAX_ERROR * self.error_tolerance and self.drift_tolerance < self.initial_drift_tolerance:
                self._calm += 1
                if self._calm >= RELAX_AFTER:
                    self.drift_tolerance = min(2.0 * self.drift_tolerance, self.initial_drift_tolerance)
                    self.relaxed += 1
                    self._calm = 0
            else:
                self._calm = 0

    def _usable(self, req) -> StripLoads | None:
        if self._pending is not None:
            ans = self._pending.wait() if isinstance(self._pending, Pending) else self._pending
            self._pending = None
            if ans is not None:
                self._note(ans)
                self._lin = ans if ans.jacobian is not None and ans.step == req.step else None
        lin = self._lin
        if lin is None or lin.step != req.step or not math.isclose(lin.t, req.t, rel_tol=0.0, abs_tol=1e-12):
            return None
        if not _same_inputs(self._inputs, (req.deflections, req.wind)):
            return None
        if self._last is None or self._last.step != req.step:
            # the step's first trial is the integrator's predictor: where the sub-iterations start, not
            # where they end; the guard watches the iterates that follow (they approach the accepted one)
            return lin
        dm = (pack_motion(req.motion) - lin.point)[:, NONLINEAR_COLUMNS]
        J = lin.jacobian[:, :, NONLINEAR_COLUMNS]
        first = np.max(np.abs(np.einsum("kij,kj->ki", J, dm)))
        scale = max(np.max(np.abs(lin.force)), np.max(np.abs(lin.moment)), 1e-300)
        return lin if first <= self.drift_tolerance * scale else None


def _same_inputs(a, b) -> bool:
    if a is None:
        return False
    (da, wa), (db, wb) = a, b
    if (da or None) != (db or None):
        return False
    if wa is None or wb is None:
        return wa is None and wb is None
    return bool(np.array_equal(np.asarray(wa), np.asarray(wb)))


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
        lin = self.provider._lin if isinstance(self.provider, LinearizedLoads) else None
        if lin is not None and lin.jacobian is not None:
            S_aero = _linearized_tangent(self, ev, lin.jacobian, gp, bp)
            if S_aero is not None:
                S[:nq, :nq] += S_aero
                return S
        m = self.model
        aev = m.evaluate(ev.kin, ev.beta, np.zeros(m.n_states), ev.t, ev.C_BG, None, dynamic=True,
                         deflections=getattr(ev, "deflections", None), wind=getattr(ev, "wind", None))
        from .strips import tangent_blocks

        S_qq, S_ql, S_lq = tangent_blocks(m, aev, ev.kin, base.T, gp)
        S_ll = m.inflow_tangent(aev, gp)
        S[:nq, :nq] += S_qq - S_ql @ np.linalg.solve(S_ll, S_lq)
        return S


def _linearized_tangent(psys, ev, J: np.ndarray, gp: float, bp: float) -> np.ndarray | None:
        """d(-Q_aero)/dx of the linearized loads L0 + J (m(x) - m0): the step's load derivatives with
        respect to the strip motion (aerodynamic stiffness and damping, apparent mass, the inflow's
        response: all in J) chained with the strip motion's first-order dependence on x
        (d p = b' J_p, d R = (b' J_theta) x R, d v = g' J_p, d omega = g' J_theta, d acc = J_p,
        d omega_dot = J_theta; the rates of the Jacobians are left out, as in the structural part).
        None when the strip Jacobians are not available (the condensed tangent is used then)."""
        try:
            from .strips import _strip_jacobians

            Jp, Jt, P, Th = _strip_jacobians(psys.model, ev.kin, psys.structure.T)
        except (ImportError, AttributeError):
            return None
        R = psys.model.strip_motion(ev.kin, ev.beta, None, dynamic=False).R
        n, _, nq = Jp.shape
        M = np.zeros((n, MOTION_WIDTH, nq))
        dtheta = bp * np.transpose(Jt, (0, 2, 1))  # (n, nq, 3)
        for c in range(3):  # column c of R: rows 3 a + c of the packed rotation
            M[:, [c, 3 + c, 6 + c], :] = np.transpose(np.cross(dtheta, R[:, None, :, c]), (0, 2, 1))
        M[:, 9:12] = bp * Jp
        M[:, 12:15] = gp * Jp
        M[:, 15:18] = Jp
        M[:, 18:21] = gp * Jt
        M[:, 21:24] = Jt
        dL = np.einsum("kij,kjn->kin", J, M)  # (n, 6, nq)
        return -(np.einsum("kin,kim->nm", P, dL[:, :3]) + np.einsum("kin,kim->nm", Th, dL[:, 3:]))


def _copy(ev: Evaluation, cls, **changes):
    kw = {f.name: getattr(ev, f.name) for f in fields(Evaluation)}
    kw.update(changes)
    return cls(**kw)


def step_inputs(inputs: dict | None, step: int, dt: float) -> dict:
    """The inputs of a step with the coupling's place in the protocol added."""
    out = dict(inputs or {})
    out["coupling"] = Exchange(STEP, step, dt)
    return out


def in_process(system: BeamSystem, params: AlphaParams, scheme: str = "predicted") -> tuple[PartitionedSystem,
                                                                                           InflowServer]:
    """The partitioned system with its aero side in this process: what an aero node computes, without
    a graph (offline runs reproduce a node-mode launch with it)."""
    server = InflowServer(system.aero, params)
    return partition(system, server, scheme), server


def partition(system: BeamSystem, provider: Callable[[LoadRequest], StripLoads],
              scheme: str = "predicted") -> PartitionedSystem:
    """The same system with its aerodynamics answered by `provider` (e.g. an aero node).  `scheme`:
    "predicted" (one answer per step, see the module docstring), "linearized", or "exact" (a round
    trip per sub-iterate)."""
    if system.aero is None:
        raise ValueError("the system has no aerodynamic model to partition")
    if system.n_body:
        raise ValueError(FREE_FLIGHT_NODE)
    if scheme not in SCHEMES:
        raise ValueError(f"coupling scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    if scheme != "exact":
        provider = LinearizedLoads(provider, predict=scheme == "predicted")
    return PartitionedSystem(replace(system, aero=None), system.aero, provider)


def coupling_of(system) -> LinearizedLoads | None:
    """The solver-side linearization of a partitioned system (None for the exact scheme or no coupling)."""
    p = getattr(system, "provider", None) if isinstance(system, PartitionedSystem) else None
    return p if isinstance(p, LinearizedLoads) else None
