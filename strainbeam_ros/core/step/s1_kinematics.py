"""Stage 1 of a step: strains -> frames, Jacobian twists, velocities, J_dot eps_dot (paper Eq. 4-6, 9).

Update (G, Gs, XiF, XiO, V, Vd, Gdd) given (eps, eps_dot) over a Layout.

Perturbing element j's strains moves every station downstream of it by the spatial twist
XiF[j] per unit strain (at j's end and beyond) and the stations inside j by XiO[k], so
    J_theta_eps, J_p_eps, J_h_eps (Eq. 5-6)  =  the rows of those twists acting on h,
never formed as matrices.  Velocities are twist prefix sums along the tree:
    V_k = sum_{j upstream} XiF_j eps_dot_j + XiO_k eps_dot_e,
and the spatial acceleration at zero strain acceleration (the J_dot eps_dot of Eq. 9) adds,
per element, the rate of its twist contribution X = Ad_Gs J_l(sigma xi) sigma xi_dot:
    d/dt X = ad_{V_start} X + Ad_Gs D(J_l(x) y)[y],   x = sigma xi, y = sigma xi_dot
(se3.jl_rate), and G_ddot = (Vd^ + V^ V^) G.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .se3 import Ad, ad, exp_left_jacobian, jl_rate

# strain (eps_x, kx, ky, kz) -> twist component (omega; v): eps_x -> v_x, kappa_i -> omega_i
_S_ROW = (3, 0, 1, 2)


@njit(cache=True, inline="always")
def _mat4(A, B, out):
    for i in range(4):
        for j in range(4):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j] + A[i, 3] * B[3, j]


@njit(cache=True, inline="always")
def _station(Gs, xi, xid, sigma, Vstart, Vdstart, dynamic, G, XiO, V, Vd, Gdd, v6, m4, m6, m3):
    """One station at arc sigma into an element that starts at frame Gs with spatial velocity
    Vstart and acceleration Vdstart (zero strain acceleration).  v6 (6, 6), m4 (2, 4, 4), m6 (6, 6),
    m3 (10, 3, 3) are scratch."""
    x = v6[0]
    y = v6[1]
    col = v6[2]
    tw = v6[3]
    X = v6[4]
    f = v6[5]
    E = m4[0]
    W = m4[1]
    J = m6
    for i in range(6):
        x[i] = sigma * xi[i]
        y[i] = sigma * xid[i]
    exp_left_jacobian(x, E, J, m3)
    _mat4(Gs, E, G)
    for c in range(4):
        r = _S_ROW[c]
        for i in range(6):
            col[i] = sigma * J[i, r]
        Ad(Gs, col, tw)
        for i in range(6):
            XiO[i, c] = tw[i]
    if not dynamic:
        return
    # own element's velocity contribution X = Ad_Gs J_l(x) y
    for i in range(6):
        col[i] = 0.0
        for j in range(6):
            col[i] += J[i, j] * y[j]
    Ad(Gs, col, X)
    for i in range(6):
        V[i] = Vstart[i] + X[i]
    # its rate: ad_{V_start} X + Ad_Gs D(J_l(x) y)[y]
    jl_rate(x, y, f)
    Ad(Gs, f, tw)
    ad(Vstart, X, col)
    for i in range(6):
        Vd[i] = Vdstart[i] + col[i] + tw[i]
    # G_ddot = (Vd^ + V^ V^) G
    W[3, 0] = 0.0
    W[3, 1] = 0.0
    W[3, 2] = 0.0
    W[3, 3] = 0.0
    w0, w1, w2 = V[0], V[1], V[2]
    v0, v1, v2 = V[3], V[4], V[5]
    # V^ V^ = [[w^ w^, w^ v], [0, 0]]
    W[0, 0] = -(w1 * w1 + w2 * w2)
    W[1, 1] = -(w0 * w0 + w2 * w2)
    W[2, 2] = -(w0 * w0 + w1 * w1)
    W[0, 1] = w0 * w1
    W[1, 0] = w0 * w1
    W[0, 2] = w0 * w2
    W[2, 0] = w0 * w2
    W[1, 2] = w1 * w2
    W[2, 1] = w1 * w2
    W[0, 3] = w1 * v2 - w2 * v1
    W[1, 3] = w2 * v0 - w0 * v2
    W[2, 3] = w0 * v1 - w1 * v0
    a0, a1, a2 = Vd[0], Vd[1], Vd[2]
    W[0, 1] -= a2
    W[0, 2] += a1
    W[1, 0] += a2
    W[1, 2] -= a0
    W[2, 0] -= a1
    W[2, 1] += a0
    W[0, 3] += Vd[3]
    W[1, 3] += Vd[4]
    W[2, 3] += Vd[5]
    _mat4(W, G, Gdd)


@njit(cache=True)
def chain_kinematics(el_ds, el_parent, el_end, el_member, roots, st_el, st_sigma,
                     eps, eps_dot, dynamic, G, Gs, XiF, XiO, V, Vd, Gdd, Vstart, Vdstart):
    """Update station frames G (K,4,4), element start frames Gs (E,4,4), Jacobian twists XiF (E,6,4)
    and XiO (K,6,4), and if `dynamic`: station velocities V (K,6), accelerations at zero strain
    acceleration Vd (K,6), Gdd (K,4,4), element start velocities/accelerations (E,6), given strains
    eps (E,4) and rates eps_dot (E,4) (V, Vd, Gdd are left as they are when not `dynamic`).  Elements must be topologically sorted (parent < e);
    an element with el_parent < 0 starts at its member's root frame roots[el_member[e]] (in B); the first
    element of a member hung from another starts at the joint, G[end of its parent element] @ roots[member]
    (roots then holds the joint's constant offset in the parent's local frame).  A rigid joint carries the
    spatial velocity and acceleration twists over unchanged (every frame fixed to one rigid body has the same
    spatial twist), so the prefix sums below need nothing else at a joint."""
    E_n = el_ds.shape[0]
    K = st_el.shape[0]
    xi = np.empty((E_n, 6))
    xid = np.zeros((E_n, 6))
    for e in range(E_n):
        xi[e, 0] = eps[e, 1]
        xi[e, 1] = eps[e, 2]
        xi[e, 2] = eps[e, 3]
        xi[e, 3] = 1.0 + eps[e, 0]
        xi[e, 4] = 0.0
        xi[e, 5] = 0.0
        if dynamic:
            xid[e, 0] = eps_dot[e, 1]
            xid[e, 1] = eps_dot[e, 2]
            xid[e, 2] = eps_dot[e, 3]
            xid[e, 3] = eps_dot[e, 0]
    v6 = np.empty((6, 6))
    m4 = np.empty((2, 4, 4))
    m6 = np.empty((6, 6))
    m3 = np.empty((10, 3, 3))
    # elements in tree order: start frame, its end station (-> XiF) and the start state of its children
    for e in range(E_n):
        p = el_parent[e]
        if p < 0:
            Gs[e] = roots[el_member[e]]
            for i in range(6):
                Vstart[e, i] = 0.0
                Vdstart[e, i] = 0.0
        else:
            if el_member[p] != el_member[e]:
                _mat4(G[el_end[p]], roots[el_member[e]], Gs[e])
            else:
                Gs[e] = G[el_end[p]]
            if dynamic:
                for i in range(6):
                    Vstart[e, i] = V[el_end[p], i]
                    Vdstart[e, i] = Vd[el_end[p], i]
        k = el_end[e]
        _station(Gs[e], xi[e], xid[e], el_ds[e], Vstart[e], Vdstart[e], dynamic, G[k], XiO[k], V[k], Vd[k],
                 Gdd[k], v6, m4, m6, m3)
        XiF[e] = XiO[k]
    # every other station (mid nodes, load stations) from its element's start
    for k in range(K):
        e = st_el[k]
        if el_end[e] == k:
            continue
        if st_sigma[k] == 0.0 and el_parent[e] < 0:
            G[k] = Gs[e]
            XiO[k] = 0.0
            if dynamic:
                V[k] = 0.0
                Vd[k] = 0.0
                Gdd[k] = 0.0
            continue
        _station(Gs[e], xi[e], xid[e], st_sigma[k], Vstart[e], Vdstart[e], dynamic, G[k], XiO[k], V[k], Vd[k],
                 Gdd[k], v6, m4, m6, m3)


@njit(cache=True)
def station_twists(el_parent, el_end, st_el, XiF, XiO, rate, out):
    """Update out (K,6) = spatial twists of the stations for a strain rate (or acceleration) (E,4):
    J_he applied to it, by prefix sums along the tree."""
    E_n = XiF.shape[0]
    pre = np.zeros((E_n, 6))
    for e in range(E_n):
        p = el_parent[e]
        if p >= 0:
            for i in range(6):
                s = pre[p, i]
                for c in range(4):
                    s += XiF[p, i, c] * rate[p, c]
                pre[e, i] = s
    for k in range(st_el.shape[0]):
        e = st_el[k]
        for i in range(6):
            s = pre[e, i]
            for c in range(4):
                s += XiO[k, i, c] * rate[e, c]
            out[k, i] = s


@njit(cache=True)
def h_rates(G, tw, out):
    """Update out (N,4,3), the rates of h = (p, w_x, w_y, w_z) (Eq. 4) of frames G (N,4,4) moving with
    spatial twists tw (N,6): p_dot = v + omega x p, w_dot = omega x w."""
    for k in range(out.shape[0]):
        w0, w1, w2 = tw[k, 0], tw[k, 1], tw[k, 2]
        x0, x1, x2 = G[k, 0, 3], G[k, 1, 3], G[k, 2, 3]
        out[k, 0, 0] = tw[k, 3] + w1 * x2 - w2 * x1
        out[k, 0, 1] = tw[k, 4] + w2 * x0 - w0 * x2
        out[k, 0, 2] = tw[k, 5] + w0 * x1 - w1 * x0
        for a in range(3):
            x0, x1, x2 = G[k, 0, a], G[k, 1, a], G[k, 2, a]
            out[k, 1 + a, 0] = w1 * x2 - w2 * x1
            out[k, 1 + a, 1] = w2 * x0 - w0 * x2
            out[k, 1 + a, 2] = w0 * x1 - w1 * x0


@njit(cache=True)
def h_of(G, out):
    """Update out (N,4,3) = h (Eq. 4) of frames G: position, then the axes w_x, w_y, w_z."""
    for k in range(out.shape[0]):
        for i in range(3):
            out[k, 0, i] = G[k, i, 3]
            out[k, 1, i] = G[k, i, 0]
            out[k, 2, i] = G[k, i, 1]
            out[k, 3, i] = G[k, i, 2]


@njit(cache=True)
def h_wrench(G, f_h, out):
    """Update out (N,6): wrench (moment; force) about B's origin of forces f_h (N,4,3) conjugate to
    h at frames G: f . delta h = delta theta . (p x f_p + sum_a w_a x f_a) + delta v . f_p."""
    for k in range(out.shape[0]):
        m0 = 0.0
        m1 = 0.0
        m2 = 0.0
        for r in range(4):
            c = 3 if r == 0 else r - 1
            u0, u1, u2 = G[k, 0, c], G[k, 1, c], G[k, 2, c]
            f0, f1, f2 = f_h[k, r, 0], f_h[k, r, 1], f_h[k, r, 2]
            m0 += u1 * f2 - u2 * f1
            m1 += u2 * f0 - u0 * f2
            m2 += u0 * f1 - u1 * f0
        out[k, 0] = m0
        out[k, 1] = m1
        out[k, 2] = m2
        out[k, 3] = f_h[k, 0, 0]
        out[k, 4] = f_h[k, 0, 1]
        out[k, 5] = f_h[k, 0, 2]


@njit(cache=True)
def generalized(el_parent, el_member, root_node, el_mid, el_end, XiF, XiO, W, Q):
    """Update Q (E,4) = J^T of node wrenches W (Nn,6) (moment; force about B's origin):
    Q_e = XiF_e^T D_e + XiO_mid^T W_mid, D_e the wrenches at e's end and everywhere downstream of it, by
    suffix sums over the tree: children (parent > ... > child in the sorted order) push their D, their mid
    node's and, across a joint, the hung member's root node's wrench up into their parent element."""
    E_n = XiF.shape[0]
    D = np.zeros((E_n, 6))
    for e in range(E_n - 1, -1, -1):
        k = el_end[e]
        m = el_mid[e]
        for i in range(6):
            D[e, i] += W[k, i]
        for c in range(4):
            s = 0.0
            for i in range(6):
                s += XiF[e, i, c] * D[e, i] + XiO[m, i, c] * W[m, i]
            Q[e, c] = s
        p = el_parent[e]
        if p >= 0:
            for i in range(6):
                D[p, i] += D[e, i] + W[m, i]
            if el_member[p] != el_member[e]:
                r = root_node[el_member[e]]
                for i in range(6):
                    D[p, i] += W[r, i]


def evaluate(el_ds, el_parent, el_end, el_member, roots, st_el, st_sigma, eps, eps_dot=None):
    """(G, XiF, XiO, V, Gdd) of every station, allocated here: `chain_kinematics` for callers outside the
    step (one member's chain, a whole structure); V and Gdd are None without eps_dot."""
    E = el_ds.shape[0]
    K = st_el.shape[0]
    dyn = eps_dot is not None
    e = np.ascontiguousarray(eps, float).reshape(E, 4)
    ed = np.ascontiguousarray(eps_dot, float).reshape(E, 4) if dyn else np.zeros((E, 4))
    G = np.empty((K, 4, 4))
    XiO = np.empty((K, 6, 4))
    V = np.zeros((K, 6))
    Gdd = np.zeros((K, 4, 4))
    XiF = np.empty((E, 6, 4))
    chain_kinematics(el_ds, el_parent, el_end, el_member, roots, st_el, st_sigma, e, ed, dyn, G,
                     np.empty((E, 4, 4)), XiF, XiO, V, np.zeros((K, 6)), Gdd, np.zeros((E, 6)), np.zeros((E, 6)))
    return G, XiF, XiO, (V if dyn else None), (Gdd if dyn else None)
