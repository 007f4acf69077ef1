"""After the step: what a run records of a state, and a block of steps without Python between them.

`outputs` is the one place a state's reported quantities are computed (node positions and the tip in G,
kinetic and strain energy, gravity potential, body velocity, total linear and angular momentum in G);
`work_step` advances the work of the external loads and of the structural damping over a step; `run`
advances n steps with s5_newton.step, evaluating the case's load histories (model.TimeFunction, Eq. 24)
itself, and records every `every`-th state through `outputs`.  It is what `solvers.simulate` uses when
nothing has to see each step in Python (no bag, no progress callback).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..rigid_body import quat_to_matrix
from . import s1_kinematics as k1
from . import s2_loads as k2
from . import s4_residual as k4
from . import s5_newton as k5

# the recorded numbers of a state (`outputs`, `run`): where each one sits in the vector
N_VEC = 26
TIP_POSITION, TIP_DISPLACEMENT, TIP_VELOCITY = slice(0, 3), slice(3, 6), slice(6, 9)
BODY_VELOCITY, MOMENTUM, BODY_POSITION, ANGULAR_MOMENTUM = slice(9, 12), slice(12, 15), slice(15, 18), slice(18, 21)
KINETIC, STRAIN, GRAVITY_POTENTIAL, EXTERNAL_WORK, DAMPING_WORK = 21, 22, 23, 24, 25


@njit(cache=True)
def outputs(L, Sy, W, u, zeta, P_B, tip, ref, nodes_G, vec):
    """Update nodes_G (Nn,3) = node positions in G and vec[:24] (layout N_VEC...) = tip position, tip
    displacement from the undeformed tip carried by B, tip velocity, body velocity, total linear momentum,
    B's position, total angular momentum about G's origin (all in G), kinetic energy, strain energy and
    gravity potential energy; returns kinetic + strain.  The state is the one last evaluated into W.

    Momenta of the paper's mass model (Eq. 4, 8: per length, the kinetic energy 1/2 sum_ab M_ab
    h_a_dot . h_b_dot on h = (p, w_x, w_y, w_z), i.e. the section's mass as director moments about the
    reference line, material point p + y w_y + z w_z): linear momentum sum_k (M h_dot)_p,k and, about B's
    origin, angular momentum int rho r x r_dot = sum_k sum_a h_a,k x (M h_dot)_a,k (the p row gives
    p x m v_cg and the director rows the rotary inertia's spin, J_y + J_z = I_torsion about w_x); about
    G's origin H_G = C^GB H_B + P_B x L_G.  Gravity potential -g . int m r_cg = -g . (m P_B + C^GB sum_k
    (M h)_p,k)."""
    Nn = L.n_nodes
    C = quat_to_matrix(zeta)
    G = W.G
    for k in range(Nn):
        for i in range(3):
            nodes_G[k, i] = P_B[i] + C[i, 0] * G[k, 0, 3] + C[i, 1] * G[k, 1, 3] + C[i, 2] * G[k, 2, 3]
    # h rates including the motion of B (J_hb beta)
    hd = W.hd.copy()
    if Sy.n_body:
        tw = np.zeros((Nn, 6))
        for k in range(Nn):
            for i in range(3):
                tw[k, i] = u[3 + i]
                tw[k, 3 + i] = u[i]
        hb = np.empty((Nn, 4, 3))
        k1.h_rates(G[:Nn], tw, hb)
        hd += hb
    Mhd = np.empty((Nn, 4, 3))
    k2.mass_apply(L.seg_a, L.seg_b, L.seg_w, L.seg_H, hd, Mhd)
    kinetic = 0.5 * np.sum(hd * Mhd)
    strain = 0.0
    for e in range(L.K_el.shape[0]):
        for i in range(4):
            for j in range(4):
                strain += 0.5 * (W.eps[e, i] - L.eps0[e, i]) * L.K_el[e, i, j] * (W.eps[e, j] - L.eps0[e, j])
    # h itself (p in column 3 of the frame, w_a in columns 0-2) and a unit translation, through the mass
    h = np.empty((Nn, 4, 3))
    one = np.zeros((Nn, 4, 3))
    for k in range(Nn):
        for i in range(3):
            h[k, 0, i] = G[k, i, 3]
            for r in range(1, 4):
                h[k, r, i] = G[k, i, r - 1]
        one[k, 0, 0] = 1.0
    Mh = np.empty((Nn, 4, 3))
    k2.mass_apply(L.seg_a, L.seg_b, L.seg_w, L.seg_H, h, Mh)
    M1 = np.empty((Nn, 4, 3))
    k2.mass_apply(L.seg_a, L.seg_b, L.seg_w, L.seg_H, one, M1)
    P = np.zeros(3)  # in B
    H = np.zeros(3)  # about B's origin, in B
    S = np.zeros(3)  # int m r_cg, in B
    mass = 0.0
    for k in range(Nn):
        mass += M1[k, 0, 0]
        for i in range(3):
            P[i] += Mhd[k, 0, i]  # the position rows of M h_dot carry m v_cg per node
            S[i] += Mh[k, 0, i]
        for r in range(4):
            a0, a1, a2 = h[k, r, 0], h[k, r, 1], h[k, r, 2]
            b0, b1, b2 = Mhd[k, r, 0], Mhd[k, r, 1], Mhd[k, r, 2]
            H[0] += a1 * b2 - a2 * b1
            H[1] += a2 * b0 - a0 * b2
            H[2] += a0 * b1 - a1 * b0
    PG = np.empty(3)
    HG = np.empty(3)
    gravity = 0.0
    for i in range(3):
        PG[i] = C[i, 0] * P[0] + C[i, 1] * P[1] + C[i, 2] * P[2]
        HG[i] = C[i, 0] * H[0] + C[i, 1] * H[1] + C[i, 2] * H[2]
        gravity -= Sy.gravity[i] * (mass * P_B[i] + C[i, 0] * S[0] + C[i, 1] * S[1] + C[i, 2] * S[2])
    HG[0] += P_B[1] * PG[2] - P_B[2] * PG[1]
    HG[1] += P_B[2] * PG[0] - P_B[0] * PG[2]
    HG[2] += P_B[0] * PG[1] - P_B[1] * PG[0]
    for i in range(3):
        vec[i] = nodes_G[tip, i]
        vec[3 + i] = nodes_G[tip, i] - P_B[i] - (C[i, 0] * ref[0] + C[i, 1] * ref[1] + C[i, 2] * ref[2])
        vec[6 + i] = C[i, 0] * hd[tip, 0, 0] + C[i, 1] * hd[tip, 0, 1] + C[i, 2] * hd[tip, 0, 2]
        vec[9 + i] = 0.0
        vec[12 + i] = PG[i]
        vec[15 + i] = P_B[i]
        vec[18 + i] = HG[i]
    vec[KINETIC] = kinetic
    vec[STRAIN] = strain
    vec[GRAVITY_POTENTIAL] = gravity
    if Sy.n_body:
        for i in range(3):
            vec[9 + i] = C[i, 0] * u[0] + C[i, 1] * u[1] + C[i, 2] * u[2]
    return kinetic + strain


@njit(cache=True)
def generalized_loads(L, Sy, X, W, zeta, Q, Qd):
    """Update Q (nq + n_body,) = the generalized external loads of the state last evaluated into W, the
    case's point and distributed loads and the loads commanded at run time ([T^T R_F; R_B], Eq. 12, 22;
    aerodynamic loads and gravity not included), and Qd (nq + n_body,) = the structural damping force
    [T^T C eps_dot; 0] (Eq. 10).  With the rates (q_dot, beta) they give the power of each."""
    Nn = L.n_nodes
    E = W.eps.shape[0]
    nq = Q.shape[0] - Sy.n_body
    C_BG = quat_to_matrix(zeta).T.copy()
    G = W.G[:Nn]
    RF = np.zeros((E, 4))
    RB = np.zeros(6)
    k2.point_loads(L.el_parent, L.st_el, W.G, W.XiF, W.XiO, C_BG, X.pl_station, X.pl_force, X.pl_moment,
                   X.pl_follower, X.pl_factor, RF, RB)
    nodal = X.ap_node.shape[0] > 0
    for d in range(X.dl_factor.shape[0]):
        nodal = nodal or X.dl_factor[d] != 0.0
    Qx = np.zeros((E, 4))
    if nodal:  # the nodal loads' pass over the whole structure only when there are any (a step's cost)
        Fn = np.zeros((Nn, 3))
        Mn = np.zeros((Nn, 3))
        k2.distributed(L.seg_a, L.seg_b, L.seg_w, G, C_BG, X.dl_weight, X.dl_force, X.dl_moment,
                       X.dl_follower, X.dl_factor, Fn, Mn)
        if X.ap_node.shape[0]:
            k2.applied(G, C_BG, X.ap_node, X.ap_weight, X.ap_force, X.ap_moment, X.ap_follower, Fn, Mn)
        wr = np.empty((Nn, 6))
        k2.node_wrench(G, Fn, Mn, wr, RB)
        k1.generalized(L.el_parent, L.el_member, L.root_node, L.el_mid, L.el_end, W.XiF, W.XiO, wr, Qx)
        RF += Qx
    k4.project(Sy, RF, Q)
    for i in range(Sy.n_body):
        Q[nq + i] = RB[i]
    if L.damping != 0.0:
        for e in range(E):
            for i in range(4):
                s = 0.0
                for j in range(4):
                    s += L.K_el[e, i, j] * W.eps_dot[e, j]
                Qx[e, i] = L.damping * s
    else:
        Qx[:] = 0.0
    k4.project(Sy, Qx, Qd)
    for i in range(Sy.n_body):
        Qd[nq + i] = 0.0


@njit(cache=True)
def work_step(L, Sy, X, W, qd, u, zeta, h, ws):
    """Advance ws = (work of the external loads, work of the damping forces, then the previous state's
    generalized loads Q, damping forces Qd and rates v = (q_dot, beta), n each) over a step of length h
    to the state last evaluated into W: dW = (h/4) (Q_n + Q_n+1) . (v_n + v_n+1), the trapezoidal rule
    for the load times the trapezoidal rule for the rate (for gamma = 1/2 the latter is the Newmark
    displacement increment itself).  h = 0 starts the record at the initial state."""
    nq = qd.shape[0]
    n = nq + Sy.n_body
    Q = np.empty(n)
    Qd = np.empty(n)
    generalized_loads(L, Sy, X, W, zeta, Q, Qd)
    v = np.empty(n)
    for i in range(nq):
        v[i] = qd[i]
    for i in range(Sy.n_body):
        v[nq + i] = u[i]
    we = 0.0
    wd = 0.0
    for i in range(n):
        vs = v[i] + ws[2 + 2 * n + i]
        we += (Q[i] + ws[2 + i]) * vs
        wd += (Qd[i] + ws[2 + n + i]) * vs
    ws[0] += 0.25 * h * we
    ws[1] += 0.25 * h * wd
    for i in range(n):
        ws[2 + i] = Q[i]
        ws[2 + n + i] = Qd[i]
        ws[2 + 2 * n + i] = v[i]


@njit(cache=True)
def run(L, Sy, X, W, Ae, AI, SA, t0, h, n_steps, every, coeffs, max_it, tol, refresh_it, max_age, time_rows,
        q, qd, qdd, a, u, u_dot, a_u, zeta, P_B, x_prev, has_prev, Sinv, tangent_state,
        tip, ref, record_nodes, ws, out_t, out_it, out_vec, out_energy, out_eps, out_nodes, out_u):
    """Advance up to n_steps steps of size h from t0 (state arrays updated in place), recording every
    `every`-th state into out_* (row r = r-th recorded state).  time_rows (P + D, 5) are the point and
    distributed loads' model.TimeFunction rows; ws the work record of `work_step`, carried on at every
    step.  Returns (steps done, status of the last step, its relative residual, records written)."""
    nq = q.shape[0]
    nu = u.shape[0]
    n = nq + nu
    P = X.pl_factor.shape[0]
    out_x = np.empty(n)
    q1 = np.empty(nq)
    qd1 = np.empty(nq)
    a1 = np.empty(nq)
    u1 = np.empty(nu)
    au1 = np.empty(nu)
    z1 = np.empty(4)
    P1 = np.empty(3)
    nodes = np.empty((L.n_nodes, 3))
    vec = np.empty(N_VEC)
    no_motion = np.empty((0, 24))
    rec = 0
    res = 0.0
    for s in range(n_steps):
        t1 = t0 + (s + 1) * h
        for i in range(time_rows.shape[0]):
            r = time_rows[i]
            f = k2.time_factor(int(r[0]), r[1], r[2], r[3], r[4], t1)
            if i < P:
                X.pl_factor[i] = f
            else:
                X.dl_factor[i - P] = f
        status, it, res = k5.step(L, Sy, X, W, Ae, AI, SA, t1, h, coeffs, max_it, tol, refresh_it, max_age,
                                  q, qd, qdd, a, u, u_dot, a_u, zeta, P_B, x_prev, has_prev, Sinv,
                                  tangent_state, out_x, q1, qd1, a1, u1, au1, z1, P1, 0.0, no_motion)
        if status != k5.CONVERGED:
            return s, status, res, rec
        for i in range(nq):
            x_prev[i] = qdd[i]
            qdd[i] = out_x[i]
        for i in range(nu):
            x_prev[nq + i] = u_dot[i]
            u_dot[i] = out_x[nq + i]
        has_prev = True
        q[:] = q1
        qd[:] = qd1
        a[:] = a1
        u[:] = u1
        a_u[:] = au1
        if Sy.n_body:
            zeta[:] = z1
            P_B[:] = P1
        work_step(L, Sy, X, W, qd, u, zeta, h, ws)
        if (s + 1) % every == 0 and rec < out_t.shape[0]:
            e = outputs(L, Sy, W, u, zeta, P_B, tip, ref, nodes, vec)
            vec[EXTERNAL_WORK] = ws[0]
            vec[DAMPING_WORK] = ws[1]
            out_t[rec] = t1
            out_it[rec] = it
            out_vec[rec] = vec
            out_energy[rec] = e
            out_eps[rec] = W.eps.reshape(-1)
            out_u[rec] = u
            if record_nodes:
                out_nodes[rec] = nodes
            rec += 1
    return n_steps, k5.CONVERGED, res, rec
