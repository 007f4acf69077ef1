"""Stage 2 of a step: the structural loads, as forces on h or nodal forces in B (paper Eq. 8, 12).

Update (out) given (kinematics, inputs).  Inertial: the paper's constant mass on h (Eq. 8,
h linear between an element's three nodes, `seg_H` per half element, and the point masses lumped
with the same interpolation) applied to the h accelerations; gravity is a uniform acceleration -g of every material point.  Elastic:
K (eps - eps0) + C eps_dot with the element-wise K ds (Eq. 8).  External: point loads at
their stations, distributed loads integrated like h (B^F, B^M of Eq. 12), loads commanded at
run time shared between the two nodes around them; all dead loads are given in G, follower
loads in the local w frame.  Every nodal load ends as a wrench (moment; force) about B's
origin, which s1_kinematics.generalized turns into strain forces (J^T F).
"""
from __future__ import annotations

import numpy as np
from numba import njit

# model.TimeFunction kinds, in the order the compiled step numbers them
TIME_KINDS = ("constant", "sine", "step", "ramp", "hat")

_THIRD = 1.0 / 3.0
_SIXTH = 1.0 / 6.0


@njit(cache=True)
def time_factor(kind, frequency, phase, start, duration, t):
    """Load history factor f(t) of model.TimeFunction (Eq. 24 for a sine); zero before `start`."""
    if kind == 0:
        return 1.0
    if t < start:
        return 0.0
    tau = t - start
    if kind == 1:
        return np.sin(frequency * tau + phase)
    if kind == 2:
        return 1.0
    if duration <= 0.0:
        return 1.0 if kind == 3 else 0.0
    if kind == 3:
        return min(1.0, tau / duration)
    # hat: up to 1 over `duration`, back to 0 over the next, then 0 (a load pulse)
    return max(0.0, 1.0 - abs(tau / duration - 1.0))


@njit(cache=True)
def mass_apply(seg_a, seg_b, seg_w, seg_H, a, out):
    """Update out (Nn,4,3) = M_h a for h accelerations a (Nn,4,3): per segment, the blocks
    seg_H[s, i, j] (x) I3 between its nodes (a half element: w [[1/3, 1/6], [1/6, 1/3]] (x) H, h linear
    between the nodes; a point mass: N N^T (x) H at its station's weights).  seg_w is the load
    integration's length only (0 on a point mass)."""
    out[:] = 0.0
    for s in range(seg_a.shape[0]):
        na = seg_a[s]
        nb = seg_b[s]
        for r in range(4):
            for c in range(4):
                haa = seg_H[s, 0, 0, r, c]
                hab = seg_H[s, 0, 1, r, c]
                hba = seg_H[s, 1, 0, r, c]
                hbb = seg_H[s, 1, 1, r, c]
                if haa == 0.0 and hab == 0.0 and hba == 0.0 and hbb == 0.0:
                    continue
                for i in range(3):
                    aa = a[na, c, i]
                    ab = a[nb, c, i]
                    out[na, r, i] += haa * aa + hab * ab
                    out[nb, r, i] += hba * aa + hbb * ab


@njit(cache=True)
def line_integrate(seg_a, seg_b, seg_w, f, out):
    """Update out (Nn,3) = nodal loads of per-length loads f (Nn,3) varying linearly between nodes."""
    out[:] = 0.0
    for s in range(seg_a.shape[0]):
        na = seg_a[s]
        nb = seg_b[s]
        w = seg_w[s]
        for i in range(3):
            out[na, i] += w * (_THIRD * f[na, i] + _SIXTH * f[nb, i])
            out[nb, i] += w * (_SIXTH * f[na, i] + _THIRD * f[nb, i])


@njit(cache=True)
def elastic(K_el, damping, eps, eps0, eps_dot, dynamic, out):
    """Update out (E,4) = K (eps - eps0) + C eps_dot, C = mu K (Eq. 8, 10)."""
    for e in range(K_el.shape[0]):
        for i in range(4):
            s = 0.0
            for j in range(4):
                d = eps[e, j] - eps0[e, j]
                if dynamic:
                    d += damping * eps_dot[e, j]
                s += K_el[e, i, j] * d
            out[e, i] = s


@njit(cache=True)
def _rot(R, v, out):
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]


@njit(cache=True)
def _add_load(G, C_BG, k, follower, force, moment, w, F, M):
    """Add w R force to F[k] and w R moment to M[k]: R = C^BG for a dead load (given in G), the node's own
    frame for a follower load (given in its w frame)."""
    R = G[k, 0:3, 0:3] if follower else C_BG
    for i in range(3):
        F[k, i] += w * (R[i, 0] * force[0] + R[i, 1] * force[1] + R[i, 2] * force[2])
        M[k, i] += w * (R[i, 0] * moment[0] + R[i, 1] * moment[1] + R[i, 2] * moment[2])


@njit(cache=True)
def distributed(seg_a, seg_b, seg_w, G, C_BG, weight, force, moment, follower, factor, F, M):
    """Accumulate the nodal loads of the case's distributed loads (Eq. 12, B^F and B^M) into F, M (Nn,3).
    weight (D,Nn) marks the nodes each load covers; force/moment (D,3) per length; factor (D,)."""
    Nn = F.shape[0]
    fn = np.zeros((Nn, 3))
    mn = np.zeros((Nn, 3))
    any_load = False
    for d in range(weight.shape[0]):
        if factor[d] == 0.0:
            continue
        any_load = True
        for k in range(Nn):
            w = weight[d, k] * factor[d]
            if w != 0.0:
                _add_load(G, C_BG, k, follower[d], force[d], moment[d], w, fn, mn)
    if not any_load:
        return
    out = np.empty((Nn, 3))
    line_integrate(seg_a, seg_b, seg_w, fn, out)
    F += out
    line_integrate(seg_a, seg_b, seg_w, mn, out)
    M += out


@njit(cache=True)
def applied(G, C_BG, node, weight, force, moment, follower, F, M):
    """Accumulate loads commanded at run time into F, M (Nn,3): load a acts on nodes node[a] (2,)
    with weights weight[a] (2,) (linear, like h), in G (dead) or in the node's w frame (follower)."""
    for a in range(node.shape[0]):
        for j in range(2):
            if weight[a, j] != 0.0:
                _add_load(G, C_BG, node[a, j], follower[a], force[a], moment[a], weight[a, j], F, M)


@njit(cache=True)
def node_wrench(G, F, M, W, RB):
    """Update W (Nn,6) = (M + p x F; F) about B's origin and add the resultant (force; moment) to RB (6,)."""
    for k in range(F.shape[0]):
        p0, p1, p2 = G[k, 0, 3], G[k, 1, 3], G[k, 2, 3]
        f0, f1, f2 = F[k, 0], F[k, 1], F[k, 2]
        m0 = M[k, 0] + p1 * f2 - p2 * f1
        m1 = M[k, 1] + p2 * f0 - p0 * f2
        m2 = M[k, 2] + p0 * f1 - p1 * f0
        W[k, 0] = m0
        W[k, 1] = m1
        W[k, 2] = m2
        W[k, 3] = f0
        W[k, 4] = f1
        W[k, 5] = f2
        RB[0] += f0
        RB[1] += f1
        RB[2] += f2
        RB[3] += m0
        RB[4] += m1
        RB[5] += m2


@njit(cache=True)
def point_loads(el_parent, st_el, G, XiF, XiO, C_BG, station, force, moment, follower, factor, QF, RB):
    """Accumulate the generalized forces of point loads at stations (Eq. 12) into QF (E,4) and their
    resultant (force; moment) about B's origin into RB (6,): J^T W of each load's wrench W, by walking
    up the tree from the station's element."""
    F = np.empty(3)
    Mo = np.empty(3)
    W = np.empty(6)
    for i in range(station.shape[0]):
        f = factor[i]
        if f == 0.0:
            continue
        k = station[i]
        R = G[k, 0:3, 0:3] if follower[i] else C_BG
        _rot(R, force[i], F)
        _rot(R, moment[i], Mo)
        F *= f
        Mo *= f
        p0, p1, p2 = G[k, 0, 3], G[k, 1, 3], G[k, 2, 3]
        W[0] = Mo[0] + p1 * F[2] - p2 * F[1]
        W[1] = Mo[1] + p2 * F[0] - p0 * F[2]
        W[2] = Mo[2] + p0 * F[1] - p1 * F[0]
        W[3] = F[0]
        W[4] = F[1]
        W[5] = F[2]
        for j in range(3):
            RB[j] += W[3 + j]
            RB[3 + j] += W[j]
        e = st_el[k]
        for c in range(4):
            s = 0.0
            for j in range(6):
                s += XiO[k, j, c] * W[j]
            QF[e, c] += s
        e = el_parent[e]
        while e >= 0:
            for c in range(4):
                s = 0.0
                for j in range(6):
                    s += XiF[e, j, c] * W[j]
                QF[e, c] += s
            e = el_parent[e]
