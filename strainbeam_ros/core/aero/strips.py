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
from functools import cached_property

import numpy as np

from . import airfoil, gusts, peters
from ..step import s3_aero as k3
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


def down_sign(asm: stc.Assembly, member: int) -> float:
    """The sign of a surface's own deflection (trailing edge down in its w frame) that puts its trailing edge
    down in B: -1 on a member whose undeformed section normal w_z points down (a left half rolled by pi),
    +1 otherwise (a vertical surface, w_z level, keeps its own convention)."""
    wz = asm.undeformed_frames()[asm.node_offsets[member], :3, 2]
    return 1.0 if wz[2] >= 0.0 else -1.0


def control_links(asm: stc.Assembly, aero: Aero) -> dict:
    """aero.controls resolved on the structure: {control: (model.Control, ((surface index, gain in the
    surface's own frame), ...))} (the case's gains are trailing edge down in B)."""
    return {c.name: (c, tuple((i, g * down_sign(asm, aero.control_surfaces[i].member)) for i, g in c.surfaces))
            for c in aero.controls}


def surface_deflections(aero: Aero, links: dict, deflections: dict | None) -> np.ndarray:
    """(n_surfaces, 2) delta, delta_dot of every control surface as the aerodynamics applies them, from
    commands naming surfaces or controls (rad, rad/s): a surface driven by a commanded control takes the
    sum of gain x control over those (each control clipped to its limits) instead of its own command or the
    case's deflection; the rest their command or the case's deflection; every deflection clipped to its
    surface's limits.  `links`: control_links."""
    css = aero.control_surfaces
    out = np.zeros((len(css), 2))
    for f, cs in enumerate(css):
        out[f] = deflections[cs.name] if deflections is not None and cs.name in deflections else (cs.deflection, 0.0)
    if deflections:
        driven = {}
        for name, (c, ln) in links.items():
            if name in deflections:
                dc, dcd = deflections[name]
                dc = min(max(dc, c.min_deflection), c.max_deflection)
                for f, k in ln:
                    d0, d1 = driven.get(f, (0.0, 0.0))
                    driven[f] = (d0 + k * dc, d1 + k * dcd)
        for f, d in driven.items():
            out[f] = d
    for f, cs in enumerate(css):
        out[f, 0] = min(max(out[f, 0], cs.min_deflection), cs.max_deflection)
    return out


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
        # per strip: the semichord and the midchord's distance in front of the reference axis (aero.planform)
        chord = np.array([aero.chord_of(m) for m in self.strip_member], float).reshape(-1)
        axis = np.array([aero.reference_axis_of(m) for m in self.strip_member], float).reshape(-1)
        self.b = 0.5 * chord
        self.d = (axis - 0.5) * chord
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
        self.controls = control_links(asm, aero)

    @property
    def n_states(self) -> int:
        return self.n_strips * self.N

    def _lump(self, f_strip: np.ndarray) -> np.ndarray:
        """(n_strips, 3) per-length load -> (Nn, 3) nodal loads: (1/4, 1/2, 1/4) ds on the element's nodes."""
        out = np.zeros((self.asm.n_nodes, 3))
        k3.lump(self.strip_node, self.strip_length, np.ascontiguousarray(f_strip, float), out)
        return out

    @cached_property
    def kernel_arrays(self) -> "k3.Aero":
        """The model as the compiled stage 3 takes it."""
        flap_mask = np.zeros((len(self.flap), self.n_strips), np.bool_)
        flap_T = np.zeros((len(self.flap), 7))
        for f, (on, cs) in enumerate(self.flap):
            flap_mask[f, on] = True
            flap_T[f] = airfoil.flap_coefficient_row(cs.hinge)
        g = self.settings.gust
        return k3.Aero(n_strips=self.n_strips, N=self.N, strip_node=self.strip_node.astype(np.int64),
                       strip_length=self.strip_length.astype(float), span_factor=self.span_factor.astype(float),
                       b=self.b.astype(float), d=self.d.astype(float),
                       drag=1.0 if self.settings.drag else 0.0, rho=float(self.rho), U=float(self.settings.speed),
                       freestream=0.0 if self.asm.free else float(self.settings.speed),
                       A=np.ascontiguousarray(self.A, float), b_vec=np.ascontiguousarray(self.b_vec, float),
                       c_vec=np.ascontiguousarray(self.c_vec, float),
                       gust=np.array([g.amplitude, g.length, g.start], float), flap_mask=flap_mask, flap_T=flap_T)

    @cached_property
    def strip_workspace(self) -> "k3.Strips":
        """Per-strip results of the compiled stage 3 for a solver that steps on this model's strips."""
        return k3.allocate_strips(self.n_strips, self.N)

    def kernel_inputs(self, t: float, deflections: dict | None = None, wind=None) -> "k3.AeroInputs":
        """What stage 3 needs at time t: the wind (in G), the surfaces' clipped deflections and rates, and
        the turbulence samples covering t (grown on demand, deterministic).  `deflections` names surfaces
        or controls (aero.controls, surface_deflections)."""
        defl = surface_deflections(self.settings, self.controls, deflections)
        w = np.zeros(3) if wind is None else np.asarray(wind, float)
        tu = self.turbulence
        if tu is None:
            return k3.AeroInputs(wind=w, deflection=defl, turb=np.zeros(0), turb_t0=0.0, turb_dt=1.0,
                                 **k3.no_linearization())
        # cover t plus a margin for the stations ahead of B (frozen field) and the rate's half step
        tu.velocity(t + 1.0 + 100.0 / self.settings.speed, 0.0)
        return k3.AeroInputs(wind=w, deflection=defl, turb=tu._cache, turb_t0=float(tu.t_start), turb_dt=float(tu.dt),
                             **k3.no_linearization())

    def strip_motion(self, k: stc.Kinematics, beta, acc=None, dynamic: bool = True) -> StripMotion:
        """The strips' kinematics in B from the beam's: `acc` (12 Nn,) are h accelerations (relative to B),
        None for zero.  This is all the aerodynamics needs of the structure (and all the solver sends a
        separate aero node)."""
        n = self.n_strips
        S = k3.allocate_strips(n, self.N)
        Nn = self.asm.n_nodes
        dyn = dynamic and k.h_dot_rel is not None
        hd = k.h_dot_rel.reshape(Nn, 4, 3) if dyn else np.zeros((Nn, 4, 3))
        ha = np.asarray(acc, float).reshape(Nn, 4, 3) if (dyn and acc is not None) else np.zeros((Nn, 4, 3))
        k3.strip_motion(self.strip_node.astype(np.int64), np.ascontiguousarray(k.G), np.ascontiguousarray(hd),
                        np.ascontiguousarray(ha), np.asarray(beta, float), dyn, S)
        return StripMotion(R=S.R, p=S.p, v=S.v, omega=S.om, acc=S.acc, omega_dot=S.omd)

    def evaluate(self, k: stc.Kinematics, beta, lam, t, C_BG, acc0=None, dynamic=True,
                 deflections: dict | None = None, wind=None, P_B=None) -> AeroEvaluation:
        """Loads and inflow residual at zero accelerations.  `deflections` maps control-surface names
        to (delta, delta_dot) in rad, rad/s (clipped to the surface's limits); missing ones keep the
        case's deflection.  P_B: B's position in G (None: G's origin, a clamped wing's)."""
        return self.loads(self.strip_motion(k, beta, acc0, dynamic), lam, t, C_BG, deflections, wind, P_B)

    def loads(self, m: StripMotion, lam, t, C_BG, deflections: dict | None = None, wind=None,
              P_B=None) -> AeroEvaluation:
        """Eq. 13-16 per strip for a given strip motion and inflow state (the compiled stage 3).  With the
        motion's full accelerations the loads include the apparent mass and `inflow_residual` is Eq. 14
        without its A lambda_dot term; with zero accelerations they are the parts the monolithic step
        completes with `linear_terms`."""
        n = self.n_strips
        S = k3.allocate_strips(n, self.N)
        for dst, src in ((S.R, m.R), (S.p, m.p), (S.v, m.v), (S.om, m.omega), (S.acc, m.acc), (S.omd, m.omega_dot)):
            dst[...] = src
        lam = np.ascontiguousarray(lam, float).reshape(n, self.N)
        k3.strip_loads(self.kernel_arrays, self.kernel_inputs(t, deflections, wind), S, lam, float(t),
                       np.ascontiguousarray(C_BG, float), np.zeros(3) if P_B is None else np.asarray(P_B, float))
        return self.evaluation_of(S)

    def evaluation_of(self, S) -> AeroEvaluation:
        """The AeroEvaluation of stage 3's per-strip results S (step.s3_aero.Strips); shares its arrays."""
        return AeroEvaluation(self._lump(S.F), self._lump(S.M), S.r_lam.reshape(-1), S.R[:, :, 1].copy(),
                              S.R[:, :, 2].copy(), S.R[:, :, 0].copy(), S.a1_y, S.a1_z, S.ydot, S.zdot, S.alpha,
                              S.lam0, S.lift, S.F, S.M)

    def linear_terms(self, aev: AeroEvaluation, k: stc.Kinematics, h_acc: np.ndarray, lam_dot: np.ndarray):
        """Loads and inflow-equation terms linear in the accelerations x: apparent mass of Eq. 13 and
        A lambda_dot - c w_dot(x) of Eq. 14.  Returns (node forces, node moments, inflow rows)."""
        n, Nn = self.n_strips, self.asm.n_nodes
        S = k3.allocate_strips(n, self.N)
        S.a1_z[...] = aev.a1_z
        F = np.zeros((Nn, 3))
        M = np.zeros((Nn, 3))
        r = np.empty((n, self.N))
        k3.linear_loads(self.kernel_arrays, S, np.ascontiguousarray(k.G), np.ascontiguousarray(h_acc, float).reshape(Nn, 4, 3),
                        np.ascontiguousarray(lam_dot, float).reshape(n, self.N), F, M, r)
        return F, M, r.reshape(-1)

    def inflow_tangent(self, aev: AeroEvaluation, gp: float) -> np.ndarray:
        """d(inflow rows)/d(lambda_dot) with d lambda / d lambda_dot = gp: block-diagonal A + gp y_dot/b."""
        n, N = self.n_strips, self.N
        S = np.zeros((n * N, n * N))
        for j in range(n):
            S[j * N:(j + 1) * N, j * N:(j + 1) * N] = self.A + gp * (aev.ydot[j] / self.b[j]) * np.eye(N)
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
    rho = model.rho
    b, d = model.b[:, None], model.d[:, None]  # per strip, against the (n_strips, nq) rows below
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
    lift_l = -2.0 * np.pi * rho * b[:, 0] * aev.ydot  # per unit lambda_0
    mom_l = -prb2[:, 0] * aev.ydot + d[:, 0] * lift_l
    gen_l = np.einsum("kin,ki->kn", P, aev.a1_z) * lift_l[:, None] + np.einsum("kin,ki->kn", Th, aev.w_x) * mom_l[:, None]
    nq = gen_l.shape[1]
    S_ql = -gp * (gen_l[:, :, None] * half_b[None, None, :]).transpose(1, 0, 2).reshape(nq, -1)
    # inflow rows: -c w_dot(x), w_dot = -z_dd + (b/2 - d) a_dd
    dw = -dz + (0.5 * b - d) * da  # (n_strips, nq)
    S_lq = -(model.c_vec[None, :, None] * dw[:, None, :]).reshape(-1, nq)
    return S_qq, S_ql, S_lq
