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
    """The equations of motion at one state, with M applied matrix-free."""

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

    def h_accelerations(self, x: np.ndarray) -> np.ndarray:
        """The part of the h accelerations (12 Nn,) that is linear in x: J_he T q_ddot + J_hb beta_dot."""
        sysm = self.system
        nq, nb = sysm.nq, sysm.n_body
        return self.kin.h_rates(sysm.eps_rate(x[:nq]), x[nq:nq + nb] if nb else None)

    def mass_times(self, x: np.ndarray) -> np.ndarray:
        """Structural M x = [T^T J_he^T; J_hb^T] M_h (J_he T x_q + J_hb x_B), by twist prefix sums and
        wrench suffix sums along each member (no Jacobian matrix is formed); zero on inflow rows."""
        sysm = self.system
        Q, QB = self.kin.generalized(sysm.asm.M_h @ self.h_accelerations(x))
        return sysm.stack(sysm.project(Q), QB, np.zeros(sysm.n_inflow))

    def residual(self, x: np.ndarray) -> np.ndarray:
        r = self.mass_times(x) + self.f
        if self.aero is not None:
            sysm = self.system
            F, Mo, r_lam = sysm.aero.linear_terms(self.aero, self.kin, self.h_accelerations(x),
                                                  x[sysm.nq + sysm.n_body:])
            Q, QB = stc.node_loads_generalized(self.kin, F, Mo)
            r = r - sysm.stack(sysm.project(Q), QB, -r_lam)
        return r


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
        return allocate(self.asm.layout, self.nq, self.n_body)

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
        """`inputs` carries what can change at every step: {"deflections": {surface: (delta, delta_dot)},
        "applied_loads": [structure.AppliedLoad, ...]}."""
        asm = self.asm
        u = np.asarray(u, float)
        beta = u[:self.n_body]
        lam = u[self.n_body:]
        eps = self.eps(q)
        eps_dot = self.eps_rate(qd)
        k = stc.kinematics(asm, eps, eps_dot if dynamic else None)
        C_GB = pose.C_GB
        C_BG = C_GB.T
        g_B = C_BG @ np.asarray(asm.structure.gravity, float) * load_scale
        Nn = asm.n_nodes
        # inertial acceleration of h at zero (q_ddot, beta_dot), minus gravity (Eq. 8-9)
        acc0 = np.zeros(12 * Nn)
        if dynamic:
            acc0 = acc0 + k.h_ddot_rel
            if asm.free:
                acc0 = acc0 + stc.frame_rate_acceleration(k, beta[0:3], beta[3:6])
        a0 = acc0 - stc.gravity_stack(Nn, g_B)
        R_F, R_B = stc.external_loads(asm, k, t, C_BG, None, scale=load_scale)
        QF, QB = k.generalized(asm.M_h @ a0)
        applied = None if inputs is None else inputs.get("applied_loads")
        if applied:
            Fx, Mx = stc.applied_node_loads(asm, k, C_BG, applied)
            QFx, QBx = stc.node_loads_generalized(k, load_scale * Fx, load_scale * Mx)
            R_F = R_F + QFx
            R_B = R_B + QBx
        r_lam = np.zeros(0)
        aev = None
        if self.aero is not None:
            aev = self.aero.evaluate(k, beta, lam, t, C_BG, acc0 if dynamic else None, dynamic=dynamic,
                                     deflections=None if inputs is None else inputs.get("deflections"),
                                     wind=None if inputs is None else inputs.get("wind"))
            QFa, QBa = stc.node_loads_generalized(k, aev.node_forces, aev.node_moments)
            R_F = R_F + QFa
            R_B = R_B + QBa
            r_lam = aev.inflow_residual
        fF = QF + asm.K @ (eps - asm.eps0) - R_F
        if dynamic:
            fF = fF + asm.C @ eps_dot
        f = self.stack(self.project(fF), QB - R_B, r_lam)
        M = self.mass_matrix(k) if with_mass else None
        scale = float(np.linalg.norm(self.project(asm.K @ (eps - asm.eps0))) + np.linalg.norm(self.project(R_F))
                      + np.linalg.norm(R_B))
        return Evaluation(system=self, f=f, kin=k, eps=eps, eps_dot=eps_dot, M=M, aero=aev, force_scale=scale,
                          h_acc0=acc0 if dynamic else None, beta=beta, C_BG=C_BG, t=t)

    def iteration_matrix(self, ev: Evaluation, gp: float, bp: float) -> np.ndarray:
        """Approximate d r / d x for the sub-iterations when q = q(x) with dq/dx = bp and
        dq_dot/dx = du/dx = gp: M + gp C + bp K, and the inflow block's own A + gp U/b.
        With aerodynamics, the apparent mass, the lift's z_dot damping and the structure-inflow
        couplings are included; the load derivatives left out slow, not change, convergence."""
        nq, nb, nl = self.nq, self.n_body, self.n_inflow
        n = nq + nb + nl
        S = np.zeros((n, n))
        S[:nq + nb, :nq + nb] = ev.M
        S[:nq, :nq] += gp * self.C_q + bp * self.K_q
        if nl:
            from .aero.strips import tangent_blocks
            if nb:
                raise NotImplementedError("aerodynamics on a free-flying structure comes with the flight issue")
            S_qq, S_ql, S_lq = tangent_blocks(self.aero, ev.aero, ev.kin, self.T, gp)
            S[:nq, :nq] += S_qq
            S[:nq, nq + nb:] = S_ql
            S[nq + nb:, :nq] = S_lq
            S[nq + nb:, nq + nb:] = self.aero.inflow_tangent(ev.aero, gp)
        return S

    def mass_matrix(self, k: stc.Kinematics) -> np.ndarray:
        """Generalized mass (Eq. 11, projected as Eq. 22) from the dense Jacobians."""
        J = k.dense_J_h()
        JT = J if self.T is None else J @ self.T
        if self.asm.free:
            JT = np.hstack([JT, stc.body_jacobian(k)])
        M = JT.T @ (self.asm.M_h @ JT)
        return 0.5 * (M + M.T)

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
    return L, Sy, loads


def step_inputs_arrays(system: "BeamSystem", t: float, inputs: dict | None):
    """step.s4_residual.Inputs at time t: the case's load factors f(t) and the loads commanded at run time."""
    from .step.s4_residual import Inputs
    L, Sy, loads = system._arrays
    asm = system.asm
    applied = None if inputs is None else inputs.get("applied_loads")
    n_ap = len(applied) if applied else 0
    ap_node = np.zeros((n_ap, 2), np.int64)
    ap_w = np.zeros((n_ap, 2))
    ap_f = np.zeros((n_ap, 3))
    ap_m = np.zeros((n_ap, 3))
    ap_fo = np.zeros(n_ap, np.bool_)
    for i, ld in enumerate(applied or ()):
        # shared between the two nodes around s with h's linear weights (structure.applied_node_loads)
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
    return Inputs(
        pl_station=loads["pl_station"], pl_force=loads["pl_force"], pl_moment=loads["pl_moment"],
        pl_follower=loads["pl_follower"], pl_factor=np.array([pl.time(t) for pl in asm.point_loads], float),
        dl_weight=loads["dl_weight"], dl_force=loads["dl_force"], dl_moment=loads["dl_moment"],
        dl_follower=loads["dl_follower"], dl_factor=np.array([dl.time(t) for dl in asm.distributed_loads], float),
        ap_node=ap_node, ap_weight=ap_w, ap_force=ap_f, ap_moment=ap_m, ap_follower=ap_fo)
