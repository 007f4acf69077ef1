"""Strip-theory coupling of the Peters inflow and thin-airfoil loads to the beam (paper II.E-G).

One strip per element of each lifting member, at the element's middle node.  Per
strip, the section's motion relative to the air is resolved in its local frame
(w_y toward the leading edge, w_z normal): y_dot, z_dot and the pitch rate
alpha_dot = omega . w_x give the loads of Eq. 13 about the midchord, moved to the
reference axis (Eq. 15) and rotated to B with C^{Ba1} (Eq. 16), a1_y along the
motion velocity in the section plane.  The per-length loads act on the element
as h does, linearly between its three nodes, which lumps them (1/4, 1/2, 1/4) ds
on the nodes; they enter Eq. 12 / 23 through the Jacobians like any distributed load.

The inflow states obey Eq. 14 in Peters & Johnson's form per strip,
    A lambda_dot + (y_dot / b) lambda = c w_dot,   lambda_0 = 1/2 b^T lambda,
w = -z_dot + (b/2 - d) alpha_dot, integrated with the structure (monolithic).
Everything linear in the accelerations (apparent mass, w_dot, A lambda_dot) is
returned separately by `linear_terms`, so the implicit integrator sees r(x)
exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import airfoil, gusts, peters
from .. import kinematics as kin
from .. import structure as stc
from ..model import Aero


@dataclass(frozen=True)
class StripMotion:
    """Per-strip kinematics resolved in B (n_strips rows): frame (columns w_x, w_y, w_z), reference-axis
    point, its velocity and acceleration, angular velocity and acceleration (inertial, body motion included)."""
    R: np.ndarray  # (n, 3, 3)
    p: np.ndarray  # (n, 3) m
    v: np.ndarray  # (n, 3) m/s
    omega: np.ndarray  # (n, 3) rad/s
    acc: np.ndarray  # (n, 3) m/s^2
    omega_dot: np.ndarray  # (n, 3) rad/s^2


@dataclass(frozen=True)
class AeroEvaluation:
    node_forces: np.ndarray  # (Nn, 3) in B, N (zero-acceleration part)
    node_moments: np.ndarray  # (Nn, 3) in B, N m
    inflow_residual: np.ndarray  # (n_strips * N,) (y_dot/b) lambda - c w_dot(0)
    # per-strip quantities reused by the acceleration-linear terms and for output
    w_y: np.ndarray
    w_z: np.ndarray
    w_x: np.ndarray
    a1_y: np.ndarray
    a1_z: np.ndarray
    ydot: np.ndarray
    zdot: np.ndarray
    alpha: np.ndarray  # local angle of attack atan2(-z_dot, y_dot), rad
    lam0: np.ndarray
    lift: np.ndarray  # per unit span, reference axis (zero-acceleration part)
    strip_forces: np.ndarray  # (n_strips, 3) per unit span, in B, N/m (before lumping on the nodes)
    strip_moments: np.ndarray  # (n_strips, 3) per unit span, in B, N m/m


class AeroModel:
    def __init__(self, asm: stc.Assembly, aero: Aero):
        self.asm = asm
        self.settings = aero
        nodes, lengths, member_of, s_mid = [], [], [], []
        for mi in aero.members:
            ch = asm.chains[mi]
            off = asm.node_offsets[mi]
            for e in range(ch.n_elements):
                nodes.append(off + 1 + 2 * e)
                lengths.append(ch.ds)
                member_of.append(mi)
                s_mid.append((e + 0.5) * ch.ds)
        self.strip_node = np.array(nodes)
        self.strip_length = np.array(lengths)
        self.strip_member = np.array(member_of)
        self.strip_s = np.array(s_mid)
        self.n_strips = len(nodes)
        self.N = aero.inflow_states
        self.A, self.b_vec, self.c_vec, _ = peters.inflow_matrices(self.N)
        self.b = 0.5 * aero.chord  # semichord
        self.d = (aero.reference_axis - 0.5) * aero.chord  # midchord in front of the reference axis
        self.rho = aero.density
        # lumping of a per-length strip load onto the element's nodes (linear h between 3 nodes)
        # finite-span correction (optional): Prandtl-type factor that vanishes at the member's tip
        self.span_factor = np.ones(self.n_strips)
        if aero.tip_loss:
            L = np.array([asm.structure.members[m].length for m in self.strip_member])
            self.span_factor = (2 / np.pi) * np.arccos(np.exp(-0.5 * np.pi * (L - self.strip_s) / self.b))
        self.turbulence = None
        if aero.turbulence.sigma > 0:
            tu = aero.turbulence
            self.turbulence = gusts.DrydenTurbulence(tu.sigma, tu.length_scale, tu.seed, tu.sample_dt,
                                                     aero.speed, t_start=-50.0 / aero.speed - 1.0)
        self.flap = []  # (strip indices, ControlSurface)
        for cs in aero.control_surfaces:
            on = np.nonzero((self.strip_member == cs.member) & (self.strip_s >= cs.s_start)
                            & (self.strip_s <= cs.s_end))[0]
            self.flap.append((on, cs))

    @property
    def n_states(self) -> int:
        return self.n_strips * self.N

    def _lump(self, f_strip: np.ndarray) -> np.ndarray:
        """(n_strips, 3) per-length load -> (Nn, 3) nodal loads: (1/4, 1/2, 1/4) ds on the element's nodes."""
        out = np.zeros((self.asm.n_nodes, 3))
        w = f_strip * self.strip_length[:, None]
        np.add.at(out, self.strip_node - 1, 0.25 * w)
        out[self.strip_node] += 0.5 * w
        np.add.at(out, self.strip_node + 1, 0.25 * w)
        return out

    def air_velocity_B(self, C_BG: np.ndarray, t: float, p_B: np.ndarray, wind=None) -> tuple[np.ndarray, np.ndarray]:
        """Air velocity at the strips and its time rate, resolved in B: freestream along -G_y plus the
        1-cosine gust (up), whose front enters at y = start ahead of B and travels aft with the flow,
        plus a commanded uniform wind (in G, held over the step)."""
        U = self.settings.speed
        free = np.array([0.0, -U, 0.0]) if wind is None else np.array([0.0, -U, 0.0]) + np.asarray(wind, float)
        V = np.tile(C_BG @ free, (self.n_strips, 1))
        Vdot = np.zeros_like(V)
        g = self.settings.gust
        if g.amplitude != 0.0:
            x = U * t - (g.start - p_B[:, 1])
            inside = (x >= 0) & (x <= g.length)
            k = 2 * np.pi / g.length
            wg = np.where(inside, 0.5 * g.amplitude * (1 - np.cos(k * x)), 0.0)
            wg_dot = np.where(inside, 0.5 * g.amplitude * k * U * np.sin(k * x), 0.0)
            up = C_BG @ np.array([0.0, 0.0, 1.0])
            V = V + wg[:, None] * up[None, :]
            Vdot = wg_dot[:, None] * up[None, :]
        if self.turbulence is not None:
            # frozen field convected aft: a station y ahead of B meets it y/U earlier
            up = C_BG @ np.array([0.0, 0.0, 1.0])
            h = self.turbulence.dt
            w = self.turbulence.velocity(t, p_B[:, 1])
            wr = (self.turbulence.velocity(t + 0.5 * h, p_B[:, 1]) - self.turbulence.velocity(max(t - 0.5 * h, 0.0), p_B[:, 1])) / h
            V = V + w[:, None] * up[None, :]
            Vdot = Vdot + wr[:, None] * up[None, :]
        return V, Vdot

    def strip_motion(self, k: stc.Kinematics, beta, acc=None, dynamic: bool = True) -> StripMotion:
        """The strips' kinematics in B from the beam's: `acc` (12 Nn,) are h accelerations (relative to B),
        None for zero.  This is all the aerodynamics needs of the structure (and all the solver sends a
        separate aero node)."""
        i = self.strip_node
        G = k.G[i]
        R = G[:, 0:3, 0:3]
        p = G[:, 0:3, 3]
        n = self.n_strips
        v, om, a, omd = (np.zeros((n, 3)) for _ in range(4))
        if dynamic and k.h_dot_rel is not None:
            hd = k.h_dot_rel.reshape(-1, 4, 3)[i]
            v = hd[:, 0]
            om = kin.angular_rate(R, hd[:, 1:4])
            if acc is not None:
                ha = acc.reshape(-1, 4, 3)[i]
                a = ha[:, 0]
                omd = kin.angular_rate(R, ha[:, 1:4])
        beta = np.asarray(beta, float)
        if len(beta):
            v = v + beta[0:3] + np.cross(beta[3:6], p)
            om = om + beta[3:6]
        return StripMotion(R=R, p=p, v=v, omega=om, acc=a, omega_dot=omd)

    def evaluate(self, k: stc.Kinematics, beta, lam, t, C_BG, acc0=None, dynamic=True,
                 deflections: dict | None = None, wind=None) -> AeroEvaluation:
        """Loads and inflow residual at zero accelerations.  `deflections` maps control-surface names
        to (delta, delta_dot) in rad, rad/s (clipped to the surface's limits); missing ones keep the
        case's deflection."""
        return self.loads(self.strip_motion(k, beta, acc0, dynamic), lam, t, C_BG, deflections, wind)

    def loads(self, m: StripMotion, lam, t, C_BG, deflections: dict | None = None, wind=None) -> AeroEvaluation:
        """Eq. 13-16 per strip for a given strip motion and inflow state.  With the motion's full
        accelerations the loads include the apparent mass and `inflow_residual` is Eq. 14 without
        its A lambda_dot term; with zero accelerations they are the parts the monolithic step
        completes with `linear_terms`."""
        w_x, w_y, w_z = m.R[:, :, 0], m.R[:, :, 1], m.R[:, :, 2]
        p, v, om, acc, omd = m.p, m.v, m.omega, m.acc, m.omega_dot
        V_air, V_air_dot = self.air_velocity_B(C_BG, t, p, wind)
        v_rel = v - V_air
        ydot = np.einsum("ki,ki->k", v_rel, w_y)
        zdot = np.einsum("ki,ki->k", v_rel, w_z)
        adot = np.einsum("ki,ki->k", om, w_x)
        zdd = np.einsum("ki,ki->k", acc, w_z)
        add = np.einsum("ki,ki->k", omd, w_x)
        lam = np.asarray(lam, float).reshape(self.n_strips, self.N)
        lam0 = 0.5 * lam @ self.b_vec
        b, d, rho = self.b, self.d, self.rho
        l_mc, m_mc, d_mc = airfoil.midchord_loads(rho, b, d, ydot, zdot, adot, zdd, add, lam0)
        # d/dt of z_dot = v_rel . w_z: acceleration part, the gust's rate, the frame rate v_rel . (omega x w_z)
        zdot_rate = zdd - np.einsum("ki,ki->k", V_air_dot, w_z) + np.einsum("ki,ki->k", v_rel, kin.cross(om, w_z))
        wdot = -zdot_rate + (0.5 * b - d) * add
        for on, cs in self.flap:
            delta, delta_dot = cs.deflection, 0.0
            if deflections is not None and cs.name in deflections:
                delta, delta_dot = deflections[cs.name]
            delta = min(max(delta, cs.min_deflection), cs.max_deflection)
            dl, dm = airfoil.flap_loads(rho, b, ydot[on], delta, delta_dot, 0.0, cs.hinge)
            l_mc = l_mc.copy()
            m_mc = m_mc.copy()
            l_mc[on] += dl
            m_mc[on] += dm
        l_ra, m_ra, d_ra = airfoil.to_reference_axis(l_mc, m_mc, d_mc, d)
        phi = np.arctan2(zdot, ydot)
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        a1_y = c * w_y + s * w_z
        a1_z = -s * w_y + c * w_z
        sf = self.span_factor
        F = (sf * l_ra)[:, None] * a1_z + (sf * d_ra)[:, None] * a1_y  # Eq. 16
        M = (sf * m_ra)[:, None] * w_x
        r_lam = ((ydot / b)[:, None] * lam - wdot[:, None] * self.c_vec[None, :]).reshape(-1)
        return AeroEvaluation(self._lump(F), self._lump(M), r_lam, w_y, w_z, w_x, a1_y, a1_z, ydot, zdot,
                              np.arctan2(-zdot, ydot), lam0, l_ra, F, M)

    def linear_terms(self, aev: AeroEvaluation, k: stc.Kinematics, h_acc: np.ndarray, lam_dot: np.ndarray):
        """Loads and inflow-equation terms linear in the accelerations x: apparent mass of Eq. 13 and
        A lambda_dot - c w_dot(x) of Eq. 14.  Returns (node forces, node moments, inflow rows)."""
        i = self.strip_node
        ha = h_acc.reshape(-1, 4, 3)[i]
        acc = ha[:, 0]
        omd = kin.angular_rate(k.G[i, 0:3, 0:3], ha[:, 1:4])
        zdd = np.einsum("ki,ki->k", acc, aev.w_z)
        add = np.einsum("ki,ki->k", omd, aev.w_x)
        b, d, rho = self.b, self.d, self.rho
        prb2 = np.pi * rho * b * b
        l_mc = prb2 * (-zdd - d * add)
        m_mc = prb2 * (-0.125 * b * b * add)
        l_ra, m_ra = l_mc, m_mc + d * l_mc
        F = (self.span_factor * l_ra)[:, None] * aev.a1_z
        M = (self.span_factor * m_ra)[:, None] * aev.w_x
        wdot = -zdd + (0.5 * b - d) * add
        ld = np.asarray(lam_dot, float).reshape(self.n_strips, self.N)
        r = (ld @ self.A.T - wdot[:, None] * self.c_vec[None, :]).reshape(-1)
        return self._lump(F), self._lump(M), r

    def inflow_tangent(self, aev: AeroEvaluation, gp: float) -> np.ndarray:
        """d(inflow rows)/d(lambda_dot) with d lambda / d lambda_dot = gp: block-diagonal A + gp y_dot/b."""
        n, N = self.n_strips, self.N
        S = np.zeros((n * N, n * N))
        for j in range(n):
            S[j * N:(j + 1) * N, j * N:(j + 1) * N] = self.A + gp * (aev.ydot[j] / self.b) * np.eye(N)
        return S


def _strip_jacobians(model: AeroModel, k: stc.Kinematics, T: np.ndarray | None):
    """J_p, J_theta (projected by T) at the strip nodes and their lumped load maps P, Theta (n_strips, nq, 3):
    P_k^T F is the generalized force of a per-length force F on strip k."""
    Jp, Jt = k.dense_J_p_theta()
    if T is not None:
        Jp = Jp @ T
        Jt = Jt @ T
    i = model.strip_node
    w = model.strip_length[:, None, None]
    P = (0.25 * Jp[i - 1] + 0.5 * Jp[i] + 0.25 * Jp[i + 1]) * w  # (n_strips, 3, nq)
    Th = (0.25 * Jt[i - 1] + 0.5 * Jt[i] + 0.25 * Jt[i + 1]) * w
    return Jp[i], Jt[i], P, Th


def tangent_blocks(model: AeroModel, aev: AeroEvaluation, k: stc.Kinematics, T, gp: float):
    """The aerodynamic parts of d r / d x the sub-iterations need to converge (paper Eq. 13-14):
    apparent mass and the z_dot damping of the lift in the structural rows, the lambda_0 coupling
    (structure <- inflow, through lambda = lambda_n + gp lambda_dot) and the w_dot coupling
    (inflow <- structure).  Returns (S_qq, S_ql, S_lq)."""
    Jp_i, Jt_i, P, Th = _strip_jacobians(model, k, T)
    b, d, rho = model.b, model.d, model.rho
    prb2 = np.pi * rho * b * b
    # strip accelerations per unit q_ddot: z_ddot = w_z . J_p, alpha_ddot = w_x . J_theta
    dz = np.einsum("ki,kin->kn", aev.w_z, Jp_i)
    da = np.einsum("ki,kin->kn", aev.w_x, Jt_i)
    # apparent mass: l = prb2 (-z_dd - d a_dd) along a1_z; m_ra = prb2 (-b^2/8 a_dd) + d l about w_x
    dl = prb2 * (-dz - d * da)
    dm = prb2 * (-0.125 * b * b * da) + d * dl
    # lift damping from z_dot (through q_dot = q_dot_n + gp x): dl/dq_dot = -2 pi rho b y_dot dz
    dl_v = -2.0 * np.pi * rho * b * aev.ydot[:, None] * dz
    dm_v = d * dl_v
    Fq = aev.a1_z[:, :, None] * (dl + gp * dl_v)[:, None, :]  # (n_strips, 3, nq)
    Mq = aev.w_x[:, :, None] * (dm + gp * dm_v)[:, None, :]
    S_qq = -(np.einsum("kin,kim->nm", P, Fq) + np.einsum("kin,kim->nm", Th, Mq))
    # lambda_0 coupling: d(lift)/d(lambda_j) = -2 pi rho b y_dot b_j / 2, d(m_mc)/d(lambda_j) = -prb2 y_dot b_j / 2
    half_b = 0.5 * model.b_vec
    lift_l = -2.0 * np.pi * rho * b * aev.ydot  # per unit lambda_0
    mom_l = -prb2 * aev.ydot + d * lift_l
    gen_l = np.einsum("kin,ki->kn", P, aev.a1_z) * lift_l[:, None] + np.einsum("kin,ki->kn", Th, aev.w_x) * mom_l[:, None]
    nq = gen_l.shape[1]
    S_ql = -gp * (gen_l[:, :, None] * half_b[None, None, :]).transpose(1, 0, 2).reshape(nq, -1)
    # inflow rows: -c w_dot(x), w_dot = -z_dd + (b/2 - d) a_dd
    dw = -dz + (0.5 * b - d) * da  # (n_strips, nq)
    S_lq = -(model.c_vec[None, :, None] * dw[:, None, :]).reshape(-1, nq)
    return S_qq, S_ql, S_lq
