"""Stage 3 of a step: strip aerodynamics and the Peters inflow (paper Eq. 13-16, 14), compiled.

Update (per-strip loads, inflow residual) given (the strips' motion, lambda, the air).  One strip per
element of each lifting member, at its mid node; the section's motion relative to the air in its
local frame (w_y toward the leading edge, w_z normal) gives y_dot, z_dot, alpha_dot = omega . w_x and
the accelerations; Eq. 13 (airfoil.eq13) about the midchord, moved to the reference axis (Eq. 15),
rotated to B with C^{Ba1} (Eq. 16, a1_y along the motion in the section plane); the per-length
loads lump (1/4, 1/2, 1/4) ds onto the element's three nodes (h linear between them).  Inflow
(Eq. 14, Peters & Johnson): A lambda_dot + (y_dot / b) lambda = c w_dot, lambda_0 = 1/2 b^T lambda,
w = -z_dot + (b/2 - d) alpha_dot.  `linear_loads` returns what is linear in the accelerations
(apparent mass, A lambda_dot - c w_dot(x)), so the implicit step sees r(x) exactly.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from ..aero.airfoil import eq13, flap_increments

Aero = namedtuple("Aero", [
    "n_strips", "N",
    "strip_node",    # (ns,) int: the strip's mid node (its element's nodes are strip_node -1, 0, +1)
    "strip_length",  # (ns,) element length
    "span_factor",   # (ns,) finite-span factor (1 without tip loss)
    "b", "d", "rho", "U",
    "A", "b_vec", "c_vec",              # Peters matrices (peters.inflow_matrices)
    "gust",          # (3,) amplitude, length, start of the 1-cosine gust
    "flap_mask",     # (nf, ns) bool
    "flap_T",        # (nf, 7) Theodorsen T1, T4, T7, T8, T10, T11, e (airfoil.flap_coefficient_row)
])

AeroInputs = namedtuple("AeroInputs", [
    "wind",          # (3,) uniform wind in G, m/s
    "deflection",    # (nf, 2) delta, delta_dot per surface (clipped to its limits)
    "turb",          # (M,) Dryden samples (empty: no turbulence)
    "turb_t0", "turb_dt",
])

Strips = namedtuple("Strips", [
    "R", "p", "v", "om", "acc", "omd",                      # motion in B (ns, 3, 3) / (ns, 3)
    "ydot", "zdot", "alpha", "lam0", "lift",                 # (ns,)
    "a1_y", "a1_z",                                          # (ns, 3)
    "F", "M",                                                # (ns, 3) per-length loads in B
    "r_lam",                                                 # (ns, N) Eq. 14 without A lambda_dot
])


def allocate_strips(ns: int, N: int) -> Strips:
    z = np.zeros
    return Strips(R=z((ns, 3, 3)), p=z((ns, 3)), v=z((ns, 3)), om=z((ns, 3)), acc=z((ns, 3)), omd=z((ns, 3)),
                  ydot=z(ns), zdot=z(ns), alpha=z(ns), lam0=z(ns), lift=z(ns), a1_y=z((ns, 3)), a1_z=z((ns, 3)),
                  F=z((ns, 3)), M=z((ns, 3)), r_lam=z((ns, N)))


@njit(cache=True)
def angular_rate(R, axis_rates, out):
    """out (3,) = omega of a rigidly rotating frame from its axis rates: 1/2 sum_a w_a x w_a_dot.
    R (3,3) has columns w_a, axis_rates (3,3) rows w_a_dot; on axis accelerations it gives omega_dot
    exactly (the omega x (omega x w) terms cancel in the sum)."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    for a in range(3):
        w0, w1, w2 = R[0, a], R[1, a], R[2, a]
        d0, d1, d2 = axis_rates[a, 0], axis_rates[a, 1], axis_rates[a, 2]
        out[0] += 0.5 * (w1 * d2 - w2 * d1)
        out[1] += 0.5 * (w2 * d0 - w0 * d2)
        out[2] += 0.5 * (w0 * d1 - w1 * d0)


@njit(cache=True)
def angular_rates(R, axis_rates, out):
    """out (K,3): angular_rate of each of K frames R (K,3,3) with axis rates (K,3,3)."""
    for k in range(R.shape[0]):
        angular_rate(R[k], axis_rates[k], out[k])


@njit(cache=True)
def strip_motion(strip_node, G, hd, acc, beta, dynamic, S):
    """Update the strips' motion in S (R, p, v, om, acc, omd) from node frames G (Nn,4,4), h rates hd and
    h accelerations acc (Nn,4,3) relative to B, and the body velocities beta (6 or 0,) (inertial)."""
    for j in range(strip_node.shape[0]):
        k = strip_node[j]
        for i in range(3):
            for c in range(3):
                S.R[j, i, c] = G[k, i, c]
            S.p[j, i] = G[k, i, 3]
        if dynamic:
            for i in range(3):
                S.v[j, i] = hd[k, 0, i]
                S.acc[j, i] = acc[k, 0, i]
            angular_rate(S.R[j], hd[k, 1:4], S.om[j])
            angular_rate(S.R[j], acc[k, 1:4], S.omd[j])
        else:
            S.v[j] = 0.0
            S.acc[j] = 0.0
            S.om[j] = 0.0
            S.omd[j] = 0.0
        if beta.shape[0]:
            p = S.p[j]
            w = beta[3:6]
            S.v[j, 0] += beta[0] + w[1] * p[2] - w[2] * p[1]
            S.v[j, 1] += beta[1] + w[2] * p[0] - w[0] * p[2]
            S.v[j, 2] += beta[2] + w[0] * p[1] - w[1] * p[0]
            for i in range(3):
                S.om[j, i] += w[i]


@njit(cache=True)
def _turbulence(AI, t):
    s = (t - AI.turb_t0) / AI.turb_dt
    k = int(np.floor(s))
    f = s - k
    return (1.0 - f) * AI.turb[k] + f * AI.turb[k + 1]


@njit(cache=True)
def strip_loads(Ae, AI, S, lam, t, C_BG):
    """Update S.(ydot, zdot, alpha, lam0, lift, a1_y, a1_z, F, M, r_lam) given the motion in S, the inflow
    lambda (ns, N), the time and B's attitude: Eq. 13-16 per strip, and Eq. 14 without A lambda_dot.
    With zero accelerations in S these are the parts `linear_loads` completes."""
    ns = Ae.n_strips
    b, d, rho, U = Ae.b, Ae.d, Ae.rho, Ae.U
    # freestream along -G_y plus the commanded wind, in B
    fr = np.empty(3)
    up = np.empty(3)
    for i in range(3):
        fr[i] = C_BG[i, 0] * AI.wind[0] + C_BG[i, 1] * (AI.wind[1] - U) + C_BG[i, 2] * AI.wind[2]
        up[i] = C_BG[i, 2]
    g_amp, g_len, g_start = Ae.gust[0], Ae.gust[1], Ae.gust[2]
    has_turb = AI.turb.shape[0] > 0
    for j in range(ns):
        Va = np.empty(3)
        Vad = np.zeros(3)
        for i in range(3):
            Va[i] = fr[i]
        py = S.p[j, 1]
        if g_amp != 0.0:
            # 1-cosine gust whose front enters `start` ahead of B and travels aft with the flow
            x = U * t - (g_start - py)
            if x >= 0.0 and x <= g_len:
                kk = 2.0 * np.pi / g_len
                wg = 0.5 * g_amp * (1.0 - np.cos(kk * x))
                wgd = 0.5 * g_amp * kk * U * np.sin(kk * x)
                for i in range(3):
                    Va[i] += wg * up[i]
                    Vad[i] = wgd * up[i]
        if has_turb:
            # frozen Dryden field convected aft: a station y ahead of B meets it y/U earlier
            h = AI.turb_dt
            w = _turbulence(AI, t + py / U)
            wr = (_turbulence(AI, t + 0.5 * h + py / U) - _turbulence(AI, max(t - 0.5 * h, 0.0) + py / U)) / h
            for i in range(3):
                Va[i] += w * up[i]
                Vad[i] += wr * up[i]
        vr = np.empty(3)
        for i in range(3):
            vr[i] = S.v[j, i] - Va[i]
        yd = zd = ad = zdd = add = 0.0
        for i in range(3):
            yd += vr[i] * S.R[j, i, 1]
            zd += vr[i] * S.R[j, i, 2]
            ad += S.om[j, i] * S.R[j, i, 0]
            zdd += S.acc[j, i] * S.R[j, i, 2]
            add += S.omd[j, i] * S.R[j, i, 0]
        l0 = 0.0
        for n in range(Ae.N):
            l0 += 0.5 * Ae.b_vec[n] * lam[j, n]
        l_mc, m_mc, d_mc = eq13(rho, b, d, yd, zd, ad, zdd, add, l0)
        for f in range(Ae.flap_mask.shape[0]):
            if Ae.flap_mask[f, j]:
                T = Ae.flap_T[f]
                dl, dm = flap_increments(rho, b, yd, AI.deflection[f, 0], AI.deflection[f, 1], 0.0,
                                         T[0], T[1], T[2], T[3], T[4], T[5], T[6], 1.0)
                l_mc += dl
                m_mc += dm
        # Eq. 15: to the reference axis (the midchord lies d in front of it)
        l_ra = l_mc
        m_ra = m_mc + d * l_mc
        # d/dt of z_dot = v_rel . w_z: acceleration part, the air's rate, the frame rate v_rel . (omega x w_z)
        o = S.om[j]
        wz0, wz1, wz2 = S.R[j, 0, 2], S.R[j, 1, 2], S.R[j, 2, 2]
        c0 = o[1] * wz2 - o[2] * wz1
        c1 = o[2] * wz0 - o[0] * wz2
        c2 = o[0] * wz1 - o[1] * wz0
        zrate = zdd - (Vad[0] * wz0 + Vad[1] * wz1 + Vad[2] * wz2) + vr[0] * c0 + vr[1] * c1 + vr[2] * c2
        wdot = -zrate + (0.5 * b - d) * add
        phi = np.arctan2(zd, yd)
        cp = np.cos(phi)
        sp = np.sin(phi)
        sf = Ae.span_factor[j]
        for i in range(3):
            wy = S.R[j, i, 1]
            wz = S.R[j, i, 2]
            S.a1_y[j, i] = cp * wy + sp * wz
            S.a1_z[j, i] = -sp * wy + cp * wz
            # Eq. 16: {0, d_ra, l_ra} and {m_ra, 0, 0} in a1
            S.F[j, i] = sf * l_ra * S.a1_z[j, i] + sf * d_mc * S.a1_y[j, i]
            S.M[j, i] = sf * m_ra * S.R[j, i, 0]
        for n in range(Ae.N):
            S.r_lam[j, n] = (yd / b) * lam[j, n] - wdot * Ae.c_vec[n]
        S.ydot[j] = yd
        S.zdot[j] = zd
        S.alpha[j] = np.arctan2(-zd, yd)
        S.lam0[j] = l0
        S.lift[j] = l_ra


@njit(cache=True)
def lump(strip_node, strip_length, f, out):
    """Accumulate per-length strip loads f (ns,3) into nodal loads out (Nn,3): (1/4, 1/2, 1/4) ds."""
    for j in range(strip_node.shape[0]):
        k = strip_node[j]
        w = strip_length[j]
        for i in range(3):
            out[k - 1, i] += 0.25 * w * f[j, i]
            out[k, i] += 0.5 * w * f[j, i]
            out[k + 1, i] += 0.25 * w * f[j, i]


@njit(cache=True)
def linear_loads(Ae, S, G, h_acc, lam_dot, F, M, r):
    """The terms linear in the accelerations x: apparent mass of Eq. 13 (nodal F, M accumulated, (Nn,3))
    for h accelerations h_acc (Nn,4,3), and r (ns,N) = A lambda_dot - c w_dot(x) of Eq. 14."""
    b, d, rho = Ae.b, Ae.d, Ae.rho
    prb2 = np.pi * rho * b * b
    omd = np.empty(3)
    fs = np.empty((Ae.n_strips, 3))
    ms = np.empty((Ae.n_strips, 3))
    for j in range(Ae.n_strips):
        k = Ae.strip_node[j]
        angular_rate(G[k, 0:3, 0:3], h_acc[k, 1:4], omd)
        zdd = 0.0
        add = 0.0
        for i in range(3):
            zdd += h_acc[k, 0, i] * G[k, i, 2]
            add += omd[i] * G[k, i, 0]
        l_mc = prb2 * (-zdd - d * add)
        m_ra = prb2 * (-0.125 * b * b * add) + d * l_mc
        sf = Ae.span_factor[j]
        for i in range(3):
            fs[j, i] = sf * l_mc * S.a1_z[j, i]
            ms[j, i] = sf * m_ra * G[k, i, 0]
        wdot = -zdd + (0.5 * b - d) * add
        for n in range(Ae.N):
            s = 0.0
            for m in range(Ae.N):
                s += Ae.A[n, m] * lam_dot[j, m]
            r[j, n] = s - wdot * Ae.c_vec[n]
    lump(Ae.strip_node, Ae.strip_length, fs, F)
    lump(Ae.strip_node, Ae.strip_length, ms, M)


def no_aero() -> Aero:
    """A model without strips, so structures without aerodynamics run the same compiled step."""
    return Aero(n_strips=0, N=1, strip_node=np.zeros(0, np.int64), strip_length=np.zeros(0), span_factor=np.zeros(0),
                b=1.0, d=0.0, rho=0.0, U=0.0, A=np.zeros((1, 1)), b_vec=np.zeros(1), c_vec=np.zeros(1),
                gust=np.zeros(3), flap_mask=np.zeros((0, 0), np.bool_), flap_T=np.zeros((0, 7)))


def no_inputs() -> AeroInputs:
    return AeroInputs(wind=np.zeros(3), deflection=np.zeros((0, 2)), turb=np.zeros(0), turb_t0=0.0, turb_dt=1.0)
