"""The beam's equations of motion in generalized coordinates (paper Eq. 10, 17, 21).

One code path serves the finite-element and the modal solutions: the strains are
eps = eps_base + T q, with T = I (FEM, q = eps) or T = Phi (modal, q = eta,
Eq. 18), and every generalized quantity is projected with T as in Eq. 22-23.
First-order unknowns u follow: the body velocities beta = (v_B, omega_B)
(resolved in B) of a free structure, then the inflow states lambda of an
aerodynamic model (Eq. 14, 17, 21).  The equations are written as

    r(x) = M(q, pose) x + f(q, q_dot, u, pose, t) + r_aero(x) = 0,
    x = (q_ddot, beta_dot, lambda_dot),

where r_aero holds the terms linear in the accelerations that the aerodynamics
adds (apparent mass, Eq. 13, and the inflow rates, Eq. 14).  Nothing here
advances time: integrators and solvers pass state in and out.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import structure as stc
from .rigid_body import quat_to_matrix


@dataclass(frozen=True)
class Pose:
    zeta: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    P_B: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def C_GB(self) -> np.ndarray:
        return quat_to_matrix(self.zeta)


@dataclass(frozen=True)
class Evaluation:
    """The equations of motion at one state (stages 1-3 of the compiled step, in its own workspace),
    with M applied matrix-free: r(x) = M x + f (Eq. 10, 17, 21)."""

    system: "BeamSystem"
    f: np.ndarray  # (nq + nu,) residual at zero accelerations
    kin: stc.Kinematics
    eps: np.ndarray
    eps_dot: np.ndarray
    M: np.ndarray | None = None  # (nq + n_body) structural generalized mass, formed only when asked for
    aero: object = None  # the aerodynamic model's evaluation at this state, if any
    force_scale: float = 0.0  # size of the forces in balance (elastic, external): the residual's yardstick
    h_acc0: np.ndarray | None = None  # h accelerations (relative to B, no gravity) at zero x
    beta: np.ndarray | None = None  # body velocities of this state
    C_BG: np.ndarray | None = None
    t: float = 0.0
    P_B: np.ndarray | None = None  # B's position in G (a free flyer meets the gust and turbulence fields there)
    work: object = None  # step.s4_residual.Work of this state
    strips: object = None  # step.s3_aero.Strips of this state
    aero_inputs: object = None  # step.s3_aero.AeroInputs it was evaluated with

    def h_accelerations(self, x: np.ndarray) -> np.ndarray:
        """The part of the h accelerations (12 Nn,) that is linear in x: J_he T q_ddot + J_hb beta_dot."""
        sysm = self.system
        nq, nb = sysm.nq, sysm.n_body
        return self.kin.h_rates(sysm.eps_rate(x[:nq]), x[nq:nq + nb] if nb else None)

    def _linear(self, x: np.ndarray) -> np.ndarray:
        from .step.s4_residual import linear
        sysm = self.system
        L, _, _, Ae = sysm._arrays
        out = np.empty(self.f.shape[0])
        AI = self.aero_inputs if self.aero_inputs is not None else sysm.aero_inputs(self.t, None)
        linear(L, sysm._arrays[1], self.work, Ae, AI, self.strips, np.ascontiguousarray(x, float), out)
        return out

    def mass_times(self, x: np.ndarray) -> np.ndarray:
        """Structural M x = [T^T J_he^T; J_hb^T] M_h (J_he T x_q + J_hb x_B), by twist prefix sums and
        wrench suffix sums along each member (no Jacobian matrix is formed); zero on inflow rows."""
        from .step.s4_residual import mass_times
        sysm = self.system
        L, Sy, _, _ = sysm._arrays
        nqb = sysm.nq + sysm.n_body
        out = np.zeros(self.f.shape[0])
        mass_times(L, Sy, self.work, np.ascontiguousarray(x[:nqb], float), out[:nqb])
        return out

    def residual(self, x: np.ndarray) -> np.ndarray:
        """r(x) = M x + f, the apparent mass and the inflow rates included (compiled, stage 4)."""
        return self._linear(x) + self.f


@dataclass(frozen=True)
class BeamSystem:
    asm: stc.Assembly
    T: np.ndarray | None = None  # (n_eps, nq); None = identity (FEM)
    eps_base: np.ndarray | None = None  # defaults to eps0 of the assembly
    aero: object = None  # aero.strips.AeroModel, or None

    @property
    def nq(self) -> int:
        return self.asm.n_eps if self.T is None else self.T.shape[1]

    @property
    def n_body(self) -> int:
        return 6 if self.asm.free else 0

    @property
    def n_inflow(self) -> int:
        return 0 if self.aero is None else self.aero.n_states

    @property
    def nu(self) -> int:
        """First-order unknowns: body velocities, then inflow states."""
        return self.n_body + self.n_inflow

    @cached_property
    def _arrays(self):
        return _system_arrays(self)

    @cached_property
    def workspace(self):
        """The compiled step's workspace (step.s4_residual.Work), allocated once per system."""
        from .step.s4_residual import allocate
        return allocate(self.asm.layout, self.nq, self.n_body, self.n_inflow)

    @cached_property
    def strip_workspace(self):
        from .step.s3_aero import allocate_strips
        _, _, _, Ae = self._arrays
        return allocate_strips(Ae.n_strips, Ae.N)

    def stack(self, qpart, body, inflow) -> np.ndarray:
        parts = [qpart]
        if self.n_body:
            parts.append(body)
        if self.n_inflow:
            parts.append(inflow)
        return np.concatenate(parts) if len(parts) > 1 else qpart

    @property
    def base(self) -> np.ndarray:
        return self.asm.eps0 if self.eps_base is None else self.eps_base

    def eps(self, q: np.ndarray) -> np.ndarray:
        return self.base + (q if self.T is None else self.T @ q)

    def eps_rate(self, qd: np.ndarray) -> np.ndarray:
        return qd if self.T is None else self.T @ qd

    def project(self, v: np.ndarray) -> np.ndarray:
        return v if self.T is None else self.T.T @ v

    def project_matrix(self, A: np.ndarray) -> np.ndarray:
        return A if self.T is None else self.T.T @ A @ self.T

    def q_of_eps(self, eps: np.ndarray) -> np.ndarray:
        """Least-squares coordinates of a strain state (exact for FEM)."""
        d = eps - self.base
        return d if self.T is None else np.linalg.lstsq(self.T, d, rcond=None)[0]

    @property
    def K_q(self) -> np.ndarray:
        return self.project_matrix(self.asm.K)

    @property
    def C_q(self) -> np.ndarray:
        return self.project_matrix(self.asm.C)

    def evaluate(self, q, qd, u, pose: Pose, t: float, load_scale: float = 1.0,
                 with_mass: bool = True, dynamic: bool = True, inputs: dict | None = None) -> Evaluation:
        """The equations at a state, by the compiled stages (step.s4_residual.evaluate) in a workspace of
        its own.  `inputs` carries what can change at every step: {"deflections": {surface: (delta,
        delta_dot)}, "applied_loads": [structure.AppliedLoad, ...], "wind": (3,) in G, "point_forces": {point-load
        index: force (3,)} replacing those case loads' force and schedule (core.thrust)}."""
        from .step import s3_aero, s4_residual
        L, Sy, _, Ae = self._arrays
        W = s4_residual.allocate(L, self.nq, self.n_body, self.n_inflow)
        SA = s3_aero.allocate_strips(Ae.n_strips, Ae.N)
        X = step_inputs_arrays(self, t, inputs)
        AI = self.aero_inputs(t, inputs)
        u = np.ascontiguousarray(u, float)
        C_BG = np.ascontiguousarray(pose.C_GB.T)
        P_B = np.ascontiguousarray(pose.P_B, float)
        scale = s4_residual.evaluate(L, Sy, X, W, np.ascontiguousarray(q, float), np.ascontiguousarray(qd, float),
                                     u, C_BG, P_B, dynamic, float(load_scale), Ae, AI, SA, float(t))
        ev = self.evaluation_of(W, SA, dynamic, u, C_BG, t, AI, P_B)
        if with_mass:
            object.__setattr__(ev, "M", self.mass_matrix(ev))
        return ev

    def evaluation_of(self, W, SA, dynamic: bool, u, C_BG, t: float, AI=None, P_B=None) -> Evaluation:
        """The Evaluation whose state is in workspace W (and strips SA); W and SA become its own."""
        kin = stc.kinematics_of(self.asm, W, dynamic)
        aev = self.aero.evaluation_of(SA) if self.aero is not None else None
        return Evaluation(system=self, f=W.f, kin=kin, eps=W.eps.reshape(-1), eps_dot=W.eps_dot.reshape(-1),
                          aero=aev, force_scale=float(W.scal[0]), h_acc0=W.acc0.reshape(-1) if dynamic else None,
                          beta=np.asarray(u)[:self.n_body], C_BG=C_BG, t=t, work=W, strips=SA,
                          P_B=np.zeros(3) if P_B is None else np.asarray(P_B, float),
                          aero_inputs=AI if AI is not None else self.aero_inputs(t, None))

    def aero_inputs(self, t: float, inputs: dict | None):
        from .step import s3_aero
        if self.aero is None:
            return s3_aero.no_inputs()
        return self.aero.kernel_inputs(t, None if inputs is None else inputs.get("deflections"),
                                       None if inputs is None else inputs.get("wind"))

    def iteration_matrix(self, ev: Evaluation, gp: float, bp: float) -> np.ndarray:
        """d r / d x for the sub-iterations when q = q(x) with dq/dx = bp and dq_dot/dx = du/dx = gp
        (step.s4_residual.iteration_matrix): M + gp C + bp K and, with aerodynamics, the apparent mass,
        the lift's z_dot damping and the structure-inflow couplings."""
        from .step.s4_residual import iteration_matrix
        L, Sy, _, Ae = self._arrays
        n = self.nq + self.nu
        S = np.empty((n, n))
        AI = ev.aero_inputs if ev.aero_inputs is not None else self.aero_inputs(ev.t, None)
        iteration_matrix(L, Sy, ev.work, Ae, AI, ev.strips, float(gp), float(bp), float(ev.t),
                         np.ascontiguousarray(ev.C_BG, float),
                         np.ascontiguousarray(ev.P_B if ev.P_B is not None else np.zeros(3), float), S)
        return S

    def mass_matrix(self, ev) -> np.ndarray:
        """Generalized mass (Eq. 11, projected as Eq. 22) by columns of the matrix-free product."""
        from .step.s4_residual import mass_matrix
        L, Sy, _, _ = self._arrays
        n = self.nq + self.n_body
        M = np.empty((n, n))
        mass_matrix(L, Sy, ev.work, M)
        return M

    def kinetic_energy(self, ev: Evaluation, u) -> float:
        hd = ev.kin.h_dot_rel
        if self.asm.free:
            hd = hd + stc.body_jacobian(ev.kin) @ np.asarray(u)[:6]
        return 0.5 * float(hd @ (self.asm.M_h @ hd))

    def strain_energy(self, eps) -> float:
        d = eps - self.asm.eps0
        return 0.5 * float(d @ self.asm.K @ d)

    def linear_momentum_G(self, ev: Evaluation, u, pose: Pose) -> np.ndarray:
        """Total linear momentum of the structure, resolved in G."""
        hd = ev.kin.h_dot_rel
        if self.asm.free:
            J_hb = stc.body_jacobian(ev.kin)
            hd = hd + J_hb @ np.asarray(u)[:6]
        Mhd = (self.asm.M_h @ hd).reshape(-1, 4, 3)
        # the position rows of M h_dot carry m v_cg per node; their sum is the momentum
        return pose.C_GB @ Mhd[:, 0].sum(axis=0)


def _system_arrays(system: "BeamSystem"):
    """(Layout, step.s4_residual.System, the case-load part of Inputs) of a system without aerodynamics."""
    from .step.s4_residual import System
    asm = system.asm
    L = asm.layout
    modal = system.T is not None
    T = np.ascontiguousarray(system.T, float) if modal else np.zeros((1, 1))
    Sy = System(T=T, modal=modal, base=np.ascontiguousarray(system.base, float).reshape(-1, 4),
                K_q=np.ascontiguousarray(system.K_q, float), C_q=np.ascontiguousarray(system.C_q, float),
                n_body=system.n_body, gravity=np.asarray(asm.structure.gravity, float))
    Nn = asm.n_nodes
    pls = asm.point_loads
    dls = asm.distributed_loads
    loads = dict(
        pl_station=np.array([Nn + i for i in range(len(pls))], np.int64),
        pl_force=np.array([pl.force for pl in pls], float).reshape(-1, 3),
        pl_moment=np.array([pl.moment for pl in pls], float).reshape(-1, 3),
        pl_follower=np.array([pl.follower for pl in pls], np.bool_),
        dl_weight=np.array(asm.dist_weights, float).reshape(len(dls), Nn),
        dl_force=np.array([dl.force for dl in dls], float).reshape(-1, 3),
        dl_moment=np.array([dl.moment for dl in dls], float).reshape(-1, 3),
        dl_follower=np.array([dl.follower for dl in dls], np.bool_),
    )
    from .step import s3_aero
    Ae = system.aero.kernel_arrays if system.aero is not None else s3_aero.no_aero()
    return L, Sy, loads, Ae


def step_inputs_arrays(system: "BeamSystem", t: float, inputs: dict | None):
    """step.s4_residual.Inputs at time t: the case's load factors f(t) and the loads commanded at run time."""
    from .step.s4_residual import Inputs
    L, Sy, loads, _ = system._arrays
    asm = system.asm
    applied = None if inputs is None else inputs.get("applied_loads")
    n_ap = len(applied) if applied else 0
    ap_node = np.zeros((n_ap, 2), np.int64)
    ap_w = np.zeros((n_ap, 2))
    ap_f = np.zeros((n_ap, 3))
    ap_m = np.zeros((n_ap, 3))
    ap_fo = np.zeros(n_ap, np.bool_)
    for i, ld in enumerate(applied or ()):
        # shared between the two nodes around s with h's linear weights
        ch = asm.chains[ld.member]
        half = 0.5 * ch.ds
        x = min(max(ld.s / half, 0.0), ch.n_nodes - 1.0)
        a = min(int(np.floor(x)), ch.n_nodes - 2)
        wb = x - a
        off = asm.node_offsets[ld.member]
        ap_node[i] = (off + a, off + a + 1)
        ap_w[i] = (1.0 - wb, wb)
        ap_f[i] = ld.force
        ap_m[i] = ld.moment
        ap_fo[i] = ld.follower
    pl_force = loads["pl_force"]
    pl_factor = np.array([pl.time(t) for pl in asm.point_loads], float)
    commanded = None if inputs is None else inputs.get("point_forces")
    if commanded:
        # a commanded point load (an engine's thrust, core.thrust) replaces its case force and schedule
        pl_force = pl_force.copy()
        for i, f in commanded.items():
            pl_force[i] = f
            pl_factor[i] = 1.0
    return Inputs(
        pl_station=loads["pl_station"], pl_force=pl_force, pl_moment=loads["pl_moment"],
        pl_follower=loads["pl_follower"], pl_factor=pl_factor,
        dl_weight=loads["dl_weight"], dl_force=loads["dl_force"], dl_moment=loads["dl_moment"],
        dl_follower=loads["dl_follower"], dl_factor=np.array([dl.time(t) for dl in asm.distributed_loads], float),
        ap_node=ap_node, ap_weight=ap_w, ap_force=ap_f, ap_moment=ap_m, ap_follower=ap_fo)
