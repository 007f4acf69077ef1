"""Stage 4 of a step: the equations of motion r(x) = M x + f and their iteration matrix (Eq. 10, 17, 21-23).

One code path for the finite-element and the modal solution: eps = eps_base + T q (T = I, q = eps,
or T = Phi, q = eta, Eq. 18) and every generalized quantity is projected with T^T (Eq. 22-23).
`evaluate` runs stages 1-2 at a state and leaves f (the residual at zero accelerations) in the
workspace; `mass_times` applies the generalized mass [T^T J_he^T; J_hb^T] M_h (J_he T x_q + J_hb x_B)
without forming J; `iteration_matrix` forms M + g'C + b'K by columns of `mass_times`.
x = (q_ddot, beta_dot); beta = (v_B, omega_B) in B for a free structure (Eq. 17).
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from . import s1_kinematics as k1
from . import s2_loads as k2
from . import s3_aero as k3

System = namedtuple("System", [
    "T",        # (n_eps, nq) modal basis; unused when modal is False
    "modal",    # bool
    "base",     # (E, 4) strains at q = 0
    "K_q",      # (nq, nq) T^T K T
    "C_q",      # (nq, nq)
    "n_body",   # 0 (clamped) or 6 (free, Eq. 17)
    "gravity",  # (3,) in G
])

Inputs = namedtuple("Inputs", [
    "pl_station", "pl_force", "pl_moment", "pl_follower", "pl_factor",   # point loads (case)
    "dl_weight", "dl_force", "dl_moment", "dl_follower", "dl_factor",    # distributed loads (case)
    "ap_node", "ap_weight", "ap_force", "ap_moment", "ap_follower",      # loads commanded at run time
])

Work = namedtuple("Work", [
    "eps", "eps_dot",                              # (E, 4)
    "G", "XiO", "V", "Vd", "Gdd",                  # stations
    "Gs", "XiF", "Vstart", "Vdstart",              # elements
    "hd", "acc0",                                  # (Nn, 4, 3) h_dot (relative to B), h accelerations at x = 0
    "f",                                           # (nq + n_body,) residual at zero accelerations
    "tw", "ha", "fh", "wr", "Qe", "Fn", "Mn",      # scratch
    "scal",                                        # (4,): force scale, ...
])


def allocate(L, nq: int, n_body: int, n_inflow: int = 0) -> Work:
    E = L.el_ds.shape[0]
    K = L.st_el.shape[0]
    Nn = L.n_nodes
    z = np.zeros
    return Work(eps=z((E, 4)), eps_dot=z((E, 4)), G=z((K, 4, 4)), XiO=z((K, 6, 4)), V=z((K, 6)), Vd=z((K, 6)),
                Gdd=z((K, 4, 4)), Gs=z((E, 4, 4)), XiF=z((E, 6, 4)), Vstart=z((E, 6)), Vdstart=z((E, 6)),
                hd=z((Nn, 4, 3)), acc0=z((Nn, 4, 3)), f=z(nq + n_body + n_inflow), tw=z((K, 6)), ha=z((Nn, 4, 3)),
                fh=z((Nn, 4, 3)), wr=z((Nn, 6)), Qe=z((E, 4)), Fn=z((Nn, 3)), Mn=z((Nn, 3)), scal=z(4))


@njit(cache=True)
def strains(Sy, q, out):
    """Update out (E,4) = eps_base + T q (or T q alone when `Sy.base` is not wanted: see rates)."""
    flat = out.reshape(-1)
    base = Sy.base.reshape(-1)
    if Sy.modal:
        for i in range(flat.shape[0]):
            s = base[i]
            for j in range(q.shape[0]):
                s += Sy.T[i, j] * q[j]
            flat[i] = s
    else:
        for i in range(flat.shape[0]):
            flat[i] = base[i] + q[i]


@njit(cache=True)
def rates(Sy, qd, out):
    """Update out (E,4) = T qd."""
    flat = out.reshape(-1)
    if Sy.modal:
        for i in range(flat.shape[0]):
            s = 0.0
            for j in range(qd.shape[0]):
                s += Sy.T[i, j] * qd[j]
            flat[i] = s
    else:
        for i in range(flat.shape[0]):
            flat[i] = qd[i]


@njit(cache=True)
def project(Sy, Qe, out):
    """Update out[:nq] = T^T Qe."""
    flat = Qe.reshape(-1)
    if Sy.modal:
        for j in range(Sy.T.shape[1]):
            s = 0.0
            for i in range(flat.shape[0]):
                s += Sy.T[i, j] * flat[i]
            out[j] = s
    else:
        for i in range(flat.shape[0]):
            out[i] = flat[i]


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def evaluate(L, Sy, X, W, q, qd, u, C_BG, P_B, dynamic, load_scale, Ae, AI, SA, t):
    """Update the workspace W at a state: kinematics, h_dot, the h accelerations at zero x (J_dot eps_dot
    and the frame-rate terms of B's motion), and f = [T^T (J^T M_h (a0 - g) + K (eps - eps0) + C eps_dot
    - R_F); J_hb^T M_h (a0 - g) - R_B; Eq. 14 without A lambda_dot] (Eq. 8-12, 17); u = (beta, lambda).
    The strips' loads at zero accelerations (stage 3) enter R_F with the other nodal loads.  Returns the
    force scale |K (eps - eps0)| + |R_F| + |R_B| (projected) the residual is measured against."""
    Nn = L.n_nodes
    nq = q.shape[0]
    beta = u[0:Sy.n_body]
    strains(Sy, q, W.eps)
    if dynamic:
        rates(Sy, qd, W.eps_dot)
    else:
        W.eps_dot[:] = 0.0
    k1.chain_kinematics(L.el_ds, L.el_parent, L.el_end, L.el_member, L.roots, L.st_el, L.st_sigma, W.eps,
                        W.eps_dot, dynamic, W.G, W.Gs, W.XiF, W.XiO, W.V, W.Vd, W.Gdd, W.Vstart, W.Vdstart)
    G = W.G[:Nn]
    if dynamic:
        k1.h_rates(G, W.V[:Nn], W.hd)
        k1.h_of(W.Gdd[:Nn], W.acc0)
    else:
        W.hd[:] = 0.0
        W.acc0[:] = 0.0
    free = Sy.n_body > 0
    if dynamic and free:
        # omega x (omega x h) + 2 omega x h_dot on every h component, omega x v_B on positions (Eq. 9)
        w = beta[3:6]
        h = np.empty(3)
        t1 = np.empty(3)
        t2 = np.empty(3)
        for k in range(Nn):
            for r in range(4):
                if r == 0:
                    for i in range(3):
                        h[i] = G[k, i, 3]
                else:
                    for i in range(3):
                        h[i] = G[k, i, r - 1]
                _cross(w, h, t1)
                _cross(w, t1, t2)
                _cross(w, W.hd[k, r], t1)
                for i in range(3):
                    W.acc0[k, r, i] += t2[i] + 2.0 * t1[i]
            _cross(w, beta[0:3], t1)
            for i in range(3):
                W.acc0[k, 0, i] += t1[i]
    # inertial and gravity forces on h
    gB = np.empty(3)
    for i in range(3):
        gB[i] = load_scale * (C_BG[i, 0] * Sy.gravity[0] + C_BG[i, 1] * Sy.gravity[1] + C_BG[i, 2] * Sy.gravity[2])
    W.ha[:] = W.acc0
    for k in range(Nn):
        for i in range(3):
            W.ha[k, 0, i] -= gB[i]
    k2.mass_apply(L.seg_a, L.seg_b, L.seg_w, L.seg_H, W.ha, W.fh)
    k1.h_wrench(G, W.fh, W.wr)
    k1.generalized(L.el_parent, L.el_member, L.root_node, L.el_mid, L.el_end, W.XiF, W.XiO, W.wr, W.Qe)
    QB = np.zeros(6)
    for k in range(Nn):
        for i in range(3):
            QB[i] += W.wr[k, 3 + i]
            QB[3 + i] += W.wr[k, i]
    # external loads: generalized R_F (E,4) and resultant R_B (force; moment) about B's origin (Eq. 12)
    RF = np.zeros((W.Qe.shape[0], 4))
    RB = np.zeros(6)
    fac = X.pl_factor * load_scale
    k2.point_loads(L.el_parent, L.st_el, W.G, W.XiF, W.XiO, C_BG, X.pl_station, X.pl_force, X.pl_moment,
                   X.pl_follower, fac, RF, RB)
    W.Fn[:] = 0.0
    W.Mn[:] = 0.0
    k2.distributed(L.seg_a, L.seg_b, L.seg_w, G, C_BG, X.dl_weight, X.dl_force, X.dl_moment, X.dl_follower,
                   X.dl_factor * load_scale, W.Fn, W.Mn)
    if X.ap_node.shape[0]:
        Fa = np.zeros((Nn, 3))
        Ma = np.zeros((Nn, 3))
        k2.applied(G, C_BG, X.ap_node, X.ap_weight, X.ap_force, X.ap_moment, X.ap_follower, Fa, Ma)
        W.Fn[:] += load_scale * Fa
        W.Mn[:] += load_scale * Ma
    if Ae.n_strips:
        k3.strip_motion(Ae.strip_node, G, W.hd, W.acc0, beta, dynamic, SA)
        if AI.lin_active:
            W.scal[1] = k3.linearized_loads(AI, SA)
        else:
            lam = u[Sy.n_body:].reshape(Ae.n_strips, Ae.N)
            SA.lam[:] = lam
            k3.strip_loads(Ae, AI, SA, lam, t, C_BG, P_B)
        k3.lump(Ae.strip_node, Ae.strip_length, SA.F, W.Fn)
        k3.lump(Ae.strip_node, Ae.strip_length, SA.M, W.Mn)
    wr = np.empty((Nn, 6))
    k2.node_wrench(G, W.Fn, W.Mn, wr, RB)
    Qx = np.empty_like(RF)
    k1.generalized(L.el_parent, L.el_member, L.root_node, L.el_mid, L.el_end, W.XiF, W.XiO, wr, Qx)
    RF += Qx
    # elastic forces and the residual at zero accelerations
    el = np.empty_like(RF)
    k2.elastic(L.K_el, L.damping, W.eps, L.eps0, W.eps_dot, dynamic, el)
    tot = W.Qe + el - RF
    project(Sy, tot, W.f)
    for i in range(Sy.n_body):
        W.f[nq + i] = QB[i] - RB[i]
    if Ae.n_strips and not AI.lin_active:
        W.f[nq + Sy.n_body:] = SA.r_lam.reshape(-1)
    # the residual's yardstick: the elastic and external forces in balance
    k2.elastic(L.K_el, L.damping, W.eps, L.eps0, W.eps_dot, np.bool_(False), el)  # not Literal[bool]
    tmp = np.empty(nq)
    project(Sy, el, tmp)
    scale = np.sqrt(np.sum(tmp * tmp))
    project(Sy, RF, tmp)
    scale += np.sqrt(np.sum(tmp * tmp)) + np.sqrt(np.sum(RB * RB))
    W.scal[0] = scale
    return scale


@njit(cache=True)
def mass_times(L, Sy, W, x, out):
    """Update out (nq + n_body,) = generalized mass times x = (q_ddot, beta_dot) (Eq. 11, 22), matrix-free:
    twist prefix sums for J_he T x_q (+ J_hb x_B), M_h, wrench suffix sums for the transposes."""
    Nn = L.n_nodes
    nq = out.shape[0] - Sy.n_body
    r = np.empty_like(W.eps)
    rates(Sy, x[:nq], r)
    k1.station_twists(L.el_parent, L.el_end, L.st_el, W.XiF, W.XiO, r, W.tw)
    if Sy.n_body:
        for k in range(Nn):
            for i in range(3):
                W.tw[k, i] += x[nq + 3 + i]
                W.tw[k, 3 + i] += x[nq + i]
    G = W.G[:Nn]
    ha = np.empty((Nn, 4, 3))
    k1.h_rates(G, W.tw[:Nn], ha)
    fh = np.empty((Nn, 4, 3))
    k2.mass_apply(L.seg_a, L.seg_b, L.seg_w, L.seg_H, ha, fh)
    wr = np.empty((Nn, 6))
    k1.h_wrench(G, fh, wr)
    Q = np.empty_like(W.eps)
    k1.generalized(L.el_parent, L.el_member, L.root_node, L.el_mid, L.el_end, W.XiF, W.XiO, wr, Q)
    project(Sy, Q, out)
    for i in range(Sy.n_body):
        out[nq + i] = 0.0
    for k in range(Nn):
        for i in range(min(Sy.n_body, 3)):
            out[nq + i] += wr[k, 3 + i]
            out[nq + 3 + i] += wr[k, i]


@njit(cache=True)
def linear(L, Sy, W, Ae, AI, SA, x, out):
    """Update out = the part of r linear in x = (q_ddot, beta_dot, lambda_dot): the generalized mass, the
    apparent mass of Eq. 13 and A lambda_dot - c w_dot(x) of Eq. 14, so r(x) = linear(x) + f exactly."""
    nqb = Sy.K_q.shape[0] + Sy.n_body
    mass_times(L, Sy, W, x[:nqb], out[:nqb])
    if Ae.n_strips == 0:
        return
    Nn = L.n_nodes
    nq = Sy.K_q.shape[0]
    # h accelerations of x (mass_times left the station twists in W.tw)
    ha = np.empty((Nn, 4, 3))
    k1.h_rates(W.G[:Nn], W.tw[:Nn], ha)
    F = np.zeros((Nn, 3))
    M = np.zeros((Nn, 3))
    if AI.lin_active:
        # the linearized loads are affine in the strips' accelerations: J's acceleration columns
        fs = np.zeros((Ae.n_strips, 3))
        ms = np.zeros((Ae.n_strips, 3))
        omd = np.empty(3)
        for j in range(Ae.n_strips):
            k = Ae.strip_node[j]
            k3.angular_rate(W.G[k, 0:3, 0:3], ha[k, 1:4], omd)
            for r in range(6):
                v = 0.0
                for i in range(3):
                    v += AI.lin_J[j, r, k3._MA + i] * ha[k, 0, i] + AI.lin_J[j, r, k3._MWD + i] * omd[i]
                if r < 3:
                    fs[j, r] = v
                else:
                    ms[j, r - 3] = v
        k3.lump(Ae.strip_node, Ae.strip_length, fs, F)
        k3.lump(Ae.strip_node, Ae.strip_length, ms, M)
        _minus_generalized(L, Sy, W, F, M, out)
        return
    rl = np.empty((Ae.n_strips, Ae.N))
    k3.linear_loads(Ae, SA, W.G, ha, x[nqb:].reshape(Ae.n_strips, Ae.N), F, M, rl)
    _minus_generalized(L, Sy, W, F, M, out)
    out[nqb:] = rl.reshape(-1)


@njit(cache=True)
def _minus_generalized(L, Sy, W, F, M, out):
    """out[:nq + n_body] -= [T^T J^T; J_hb^T] of nodal loads F, M (Nn,3) in B."""
    Nn = L.n_nodes
    nq = Sy.K_q.shape[0]
    wr = np.empty((Nn, 6))
    RB = np.zeros(6)
    k2.node_wrench(W.G, F, M, wr, RB)
    Q = np.empty_like(W.eps)
    k1.generalized(L.el_parent, L.el_member, L.root_node, L.el_mid, L.el_end, W.XiF, W.XiO, wr, Q)
    tmp = np.empty(nq)
    project(Sy, Q, tmp)
    for i in range(nq):
        out[i] -= tmp[i]
    for i in range(Sy.n_body):
        out[nq + i] -= RB[i]


@njit(cache=True)
def mass_matrix(L, Sy, W, out):
    """Update out (n, n) = the generalized mass by columns of mass_times (exactly the residual's)."""
    n = out.shape[0]
    e = np.zeros(n)
    col = np.empty(n)
    for j in range(n):
        e[j] = 1.0
        mass_times(L, Sy, W, e, col)
        e[j] = 0.0
        for i in range(n):
            out[i, j] = col[i]
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = s
            out[j, i] = s


@njit(cache=True)
def iteration_matrix(L, Sy, W, Ae, AI, SA, gp, bp, t, C_BG, P_B, out):
    """Update out = d r / d x for the sub-iterations (generalized-alpha: dq/dx = b', dq_dot/dx = du/dx = g'):
    the columns of `linear` (mass, apparent mass, inflow rows) + g' C + b' K, and with aerodynamics the
    loads' and Eq. 14's dependence on the strips' pose and velocity (s3_aero.sensitivities: the
    aerodynamic stiffness and damping), the lambda_0 coupling of the loads and the y_dot/b lambda term.
    The derivatives of M, of the gyroscopic terms and of the other loads are left out: they set the
    convergence rate of the sub-iterations, not what they converge to."""
    n = out.shape[0]
    nq = Sy.K_q.shape[0]
    nqb = nq + Sy.n_body
    Nn = L.n_nodes
    e = np.zeros(n)
    col = np.empty(n)
    rho = Ae.rho
    D = np.zeros((Ae.n_strips, 6 + Ae.N, 12))
    if Ae.n_strips and AI.lin_active:
        # the linearized loads' own derivatives: rotation theta moves R by theta^ R (row-major columns)
        for s in range(Ae.n_strips):
            for c in range(3):
                for r in range(6):
                    dR = 0.0
                    for a in range(3):
                        for b_ in range(3):
                            # d R[a, b_] / d theta_c = (e_c x R[:, b_])[a]
                            a1 = (a + 1) % 3
                            a2 = (a + 2) % 3
                            w = 0.0
                            if c == a1:
                                w = SA.R[s, a2, b_]
                            elif c == a2:
                                w = -SA.R[s, a1, b_]
                            dR += AI.lin_J[s, r, k3._MR + 3 * a + b_] * w
                    D[s, r, c] = dR
                    D[s, r, 3 + c] = AI.lin_J[s, r, k3._MP + c]
                    D[s, r, 6 + c] = AI.lin_J[s, r, k3._MV + c]
                    D[s, r, 9 + c] = AI.lin_J[s, r, k3._MW + c]
    elif Ae.n_strips:
        k3.sensitivities(Ae, AI, SA, SA.lam, t, C_BG, P_B, D)
    for j in range(n):
        if j >= nqb:
            # an inflow rate moves nothing structural (no apparent mass): its column is A in its strip's block
            s, m = (j - nqb) // Ae.N, (j - nqb) % Ae.N
            col[:] = 0.0
            for r in range(Ae.N):
                col[nqb + s * Ae.N + r] = Ae.A[r, m]
            for i in range(n):
                out[i, j] = col[i]
            continue
        e[j] = 1.0
        linear(L, Sy, W, Ae, AI, SA, e, col)
        e[j] = 0.0
        if Ae.n_strips and j < nq:
            # the loads' and Eq. 14's dependence on the strips' pose (b') and velocity (g'): the column's
            # station twist moves strip k by d theta = omega, d p = v + omega x p (sensitivities D)
            F = np.zeros((Nn, 3))
            M = np.zeros((Nn, 3))
            fs = np.zeros((Ae.n_strips, 3))
            ms = np.zeros((Ae.n_strips, 3))
            for s in range(Ae.n_strips):
                k = Ae.strip_node[s]
                th0, th1, th2 = W.tw[k, 0], W.tw[k, 1], W.tw[k, 2]
                p0, p1, p2 = W.G[k, 0, 3], W.G[k, 1, 3], W.G[k, 2, 3]
                dp0 = W.tw[k, 3] + th1 * p2 - th2 * p1
                dp1 = W.tw[k, 4] + th2 * p0 - th0 * p2
                dp2 = W.tw[k, 5] + th0 * p1 - th1 * p0
                for r in range(6 + Ae.N):
                    v = ((bp * D[s, r, 0] + gp * D[s, r, 9]) * th0 + (bp * D[s, r, 1] + gp * D[s, r, 10]) * th1
                         + (bp * D[s, r, 2] + gp * D[s, r, 11]) * th2
                         + (bp * D[s, r, 3] + gp * D[s, r, 6]) * dp0 + (bp * D[s, r, 4] + gp * D[s, r, 7]) * dp1
                         + (bp * D[s, r, 5] + gp * D[s, r, 8]) * dp2)
                    if r < 3:
                        fs[s, r] = v
                    elif r < 6:
                        ms[s, r - 3] = v
                    elif not AI.lin_active:
                        col[nqb + s * Ae.N + (r - 6)] += v
            k3.lump(Ae.strip_node, Ae.strip_length, fs, F)
            k3.lump(Ae.strip_node, Ae.strip_length, ms, M)
            _minus_generalized(L, Sy, W, F, M, col)
        for i in range(n):
            out[i, j] = col[i]
    for i in range(nq):
        for j in range(nq):
            out[i, j] += gp * Sy.C_q[i, j] + bp * Sy.K_q[i, j]
    if Ae.n_strips and not AI.lin_active:
        N = Ae.N
        for s in range(Ae.n_strips):
            # loads per unit lambda_0 (through lambda = lambda_pred + g' lambda_dot), lambda_0 = 1/2 b^T lambda
            b, d = Ae.b[s], Ae.d[s]
            prb2 = np.pi * rho * b * b
            k = Ae.strip_node[s]
            lift_l = -2.0 * np.pi * rho * b * SA.ydot[s] * Ae.span_factor[s]
            mom_l = -prb2 * SA.ydot[s] * Ae.span_factor[s] + d * lift_l
            F = np.zeros((Nn, 3))
            M = np.zeros((Nn, 3))
            fs = np.zeros((Ae.n_strips, 3))
            ms = np.zeros((Ae.n_strips, 3))
            for i in range(3):
                fs[s, i] = lift_l * SA.a1_z[s, i]
                ms[s, i] = mom_l * W.G[k, i, 0]
            k3.lump(Ae.strip_node, Ae.strip_length, fs, F)
            k3.lump(Ae.strip_node, Ae.strip_length, ms, M)
            g = np.zeros(n)
            _minus_generalized(L, Sy, W, F, M, g)
            for m in range(N):
                c = nqb + s * N + m
                w = gp * 0.5 * Ae.b_vec[m]
                for i in range(nqb):
                    out[i, c] += w * g[i]
                out[c, c] += gp * SA.ydot[s] / b

