"""After the step: what a run records of a state, and a block of steps without Python between them.

`outputs` is the one place a state's reported quantities are computed (node positions and the tip in G,
kinetic + strain energy, body velocity and total linear momentum in G); `run` advances n steps with
s5_newton.step, evaluating the case's load histories (model.TimeFunction, Eq. 24) itself, and records
every `every`-th state through `outputs`.  It is what `solvers.simulate` uses when nothing has to see
each step in Python (no bag, no progress callback).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..rigid_body import quat_to_matrix
from . import s1_kinematics as k1
from . import s2_loads as k2
from . import s5_newton as k5


@njit(cache=True)
def outputs(L, Sy, W, u, zeta, P_B, tip, ref, nodes_G, vec):
    """Update nodes_G (Nn,3) = node positions in G and vec (18,) = tip position (3), tip displacement from
    the undeformed tip carried by B (3), tip velocity (3), body velocity (3), total linear momentum (3)
    and B's position (3), all in G; returns the kinetic + strain energy.  The state is the one last evaluated into W."""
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
    for i in range(3):
        vec[i] = nodes_G[tip, i]
        vec[3 + i] = nodes_G[tip, i] - P_B[i] - (C[i, 0] * ref[0] + C[i, 1] * ref[1] + C[i, 2] * ref[2])
        vec[6 + i] = C[i, 0] * hd[tip, 0, 0] + C[i, 1] * hd[tip, 0, 1] + C[i, 2] * hd[tip, 0, 2]
        vec[9 + i] = 0.0
        vec[12 + i] = 0.0
        vec[15 + i] = P_B[i]
    if Sy.n_body:
        P = np.zeros(3)
        for k in range(Nn):
            for i in range(3):
                P[i] += Mhd[k, 0, i]  # the position rows of M h_dot carry m v_cg per node
        for i in range(3):
            vec[9 + i] = C[i, 0] * u[0] + C[i, 1] * u[1] + C[i, 2] * u[2]
            vec[12 + i] = C[i, 0] * P[0] + C[i, 1] * P[1] + C[i, 2] * P[2]
    return kinetic + strain


@njit(cache=True)
def run(L, Sy, X, W, Ae, AI, SA, t0, h, n_steps, every, coeffs, max_it, tol, refresh_it, max_age, time_rows,
        q, qd, qdd, a, u, u_dot, a_u, zeta, P_B, x_prev, has_prev, Sinv, tangent_state,
        tip, ref, record_nodes, out_t, out_it, out_vec, out_energy, out_eps, out_nodes, out_u):
    """Advance up to n_steps steps of size h from t0 (state arrays updated in place), recording every
    `every`-th state into out_* (row r = r-th recorded state).  time_rows (P + D, 5) are the point and
    distributed loads' model.TimeFunction rows.  Returns (steps done, status of the last step, its
    relative residual, records written)."""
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
    vec = np.empty(18)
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
        if (s + 1) % every == 0 and rec < out_t.shape[0]:
            e = outputs(L, Sy, W, u, zeta, P_B, tip, ref, nodes, vec)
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
