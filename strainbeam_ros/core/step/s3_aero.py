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
    "b", "d",        # (ns,) the strip's semichord and its midchord's distance in front of the reference axis
    "drag",          # 1.0: Eq. 13's d_mc acts (along the motion, Eq. 16); 0.0: left out (aero.drag: false)
    "rho", "U",      # U: the flight speed, the gust's and the turbulence's convection speed
    "freestream",    # air speed past G along -G_y: U for a clamped wing; 0 in free flight, where the body's
                     # own velocity (beta, Eq. 17) makes the relative wind
    "A", "b_vec", "c_vec",              # Peters matrices (peters.inflow_matrices)
    "gust",          # (3,) amplitude, length, start of the 1-cosine gust (its front on the air-fixed
                     # coordinate along the flight, see _section)
    "flap_mask",     # (nf, ns) bool
    "flap_T",        # (nf, 7) Theodorsen T1, T4, T7, T8, T10, T11, e (airfoil.flap_coefficient_row)
])

AeroInputs = namedtuple("AeroInputs", [
    "wind",          # (3,) uniform wind in G, m/s
    "deflection",    # (nf, 2) delta, delta_dot per surface (clipped to its limits)
    "turb",          # (M,) Dryden samples (empty: no turbulence)
    "turb_t0", "turb_dt",
    # the loads of another process linearized about a strip motion (the partitioned coupling):
    # per strip L = L0 + J (m - m0), m the motion packed as aero.partitioned.MOTION_FIELDS
    "lin_active",    # bool: use them instead of the strip model's own loads and inflow
    "lin_L0",        # (ns, 6) force, moment per length
    "lin_J",         # (ns, 6, 24)
    "lin_m0",        # (ns, 24)
])

# packed motion columns (aero.partitioned.MOTION_FIELDS): R row-major, p, v, acc, omega, omega_dot
_MR, _MP, _MV, _MA, _MW, _MWD = 0, 9, 12, 15, 18, 21

Strips = namedtuple("Strips", [
    "R", "p", "v", "om", "acc", "omd",                      # motion in B (ns, 3, 3) / (ns, 3)
    "ydot", "zdot", "alpha", "lam0", "lift",                 # (ns,)
    "a1_y", "a1_z",                                          # (ns, 3)
    "F", "M",                                                # (ns, 3) per-length loads in B
    "r_lam",                                                 # (ns, N) Eq. 14 without A lambda_dot
    "lam",                                                   # (ns, N) the inflow they were evaluated at
])


def allocate_strips(ns: int, N: int) -> Strips:
    z = np.zeros
    return Strips(R=z((ns, 3, 3)), p=z((ns, 3)), v=z((ns, 3)), om=z((ns, 3)), acc=z((ns, 3)), omd=z((ns, 3)),
                  ydot=z(ns), zdot=z(ns), alpha=z(ns), lam0=z(ns), lift=z(ns), a1_y=z((ns, 3)), a1_z=z((ns, 3)),
                  F=z((ns, 3)), M=z((ns, 3)), r_lam=z((ns, N)), lam=z((ns, N)))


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
def _air(Ae, AI, C_BG, P_B, t):
    """Freestream along -G_y plus the commanded wind, the up direction and the flight direction G_y, in B,
    and B's origin on the air-fixed coordinate along G_y: freestream t + P_B,y.  A clamped wing's air
    streams past G (B = G, P_B = 0) at U; a free flyer's air is at rest in G and B's own position moves
    it through the frozen gust and turbulence fields."""
    fr = np.empty(3)
    up = np.empty(3)
    fw = np.empty(3)
    for i in range(3):
        fr[i] = C_BG[i, 0] * AI.wind[0] + C_BG[i, 1] * (AI.wind[1] - Ae.freestream) + C_BG[i, 2] * AI.wind[2]
        up[i] = C_BG[i, 2]
        fw[i] = C_BG[i, 1]
    return fr, up, fw, Ae.freestream * t + P_B[1]


@njit(cache=True)
def _section(Ae, AI, j, R, p, v, om, acc, omd, t, fr, up, fw, xb):
    """Strip j's motion relative to the air at (R, p, v, om, acc, omd): (y_dot, z_dot, alpha_dot, z_ddot,
    alpha_ddot, w_dot), w_dot of Eq. 14 with the gust's and the turbulence's rates.  fw: G_y in B, xb: B's
    origin on the air-fixed coordinate along G_y (_air)."""
    b, d, U = Ae.b[j], Ae.d[j], Ae.U
    g_amp, g_len, g_start = Ae.gust[0], Ae.gust[1], Ae.gust[2]
    Va0, Va1, Va2 = fr[0], fr[1], fr[2]
    Vd0 = Vd1 = Vd2 = 0.0
    # the station on the air-fixed coordinate along the flight and its rate: a clamped wing's is U t + y
    # (the air moves past it); a free flyer's is its own G_y position, so the fields are met at the body's
    # actual speed and path, not at U t
    X = xb + fw[0] * p[0] + fw[1] * p[1] + fw[2] * p[2]
    Xd = Ae.freestream + fw[0] * v[0] + fw[1] * v[1] + fw[2] * v[2]
    if g_amp != 0.0:
        # 1-cosine gust frozen in the air, its front at X = start (`start` ahead of B at t = 0)
        x = X - g_start
        if x >= 0.0 and x <= g_len:
            kk = 2.0 * np.pi / g_len
            wg = 0.5 * g_amp * (1.0 - np.cos(kk * x))
            wgd = 0.5 * g_amp * kk * Xd * np.sin(kk * x)
            Va0 += wg * up[0]
            Va1 += wg * up[1]
            Va2 += wg * up[2]
            Vd0, Vd1, Vd2 = wgd * up[0], wgd * up[1], wgd * up[2]
    if AI.turb.shape[0] > 0:
        # frozen Dryden field: its samples are the air-fixed coordinate over U (a clamped station y ahead
        # of B meets it y/U earlier); one-sided difference at the run's start as before
        h = AI.turb_dt
        tau = X / U
        w = _turbulence(AI, tau)
        wr = (_turbulence(AI, tau + 0.5 * h) - _turbulence(AI, tau - min(0.5 * h, max(t, 0.0)))) / h * (Xd / U)
        Va0 += w * up[0]
        Va1 += w * up[1]
        Va2 += w * up[2]
        Vd0 += wr * up[0]
        Vd1 += wr * up[1]
        Vd2 += wr * up[2]
    vr0, vr1, vr2 = v[0] - Va0, v[1] - Va1, v[2] - Va2
    yd = vr0 * R[0, 1] + vr1 * R[1, 1] + vr2 * R[2, 1]
    zd = vr0 * R[0, 2] + vr1 * R[1, 2] + vr2 * R[2, 2]
    ad = om[0] * R[0, 0] + om[1] * R[1, 0] + om[2] * R[2, 0]
    zdd = acc[0] * R[0, 2] + acc[1] * R[1, 2] + acc[2] * R[2, 2]
    add = omd[0] * R[0, 0] + omd[1] * R[1, 0] + omd[2] * R[2, 0]
    # d/dt of z_dot = v_rel . w_z: acceleration part, the air's rate, the frame rate v_rel . (omega x w_z)
    wz0, wz1, wz2 = R[0, 2], R[1, 2], R[2, 2]
    c0 = om[1] * wz2 - om[2] * wz1
    c1 = om[2] * wz0 - om[0] * wz2
    c2 = om[0] * wz1 - om[1] * wz0
    zrate = zdd - (Vd0 * wz0 + Vd1 * wz1 + Vd2 * wz2) + vr0 * c0 + vr1 * c1 + vr2 * c2
    return yd, zd, ad, zdd, add, -zrate + (0.5 * b - d) * add


@njit(cache=True)
def _inflow_rows(Ae, j, kin, lam_j, rl):
    """rl (N,) = Eq. 14 of strip j without A lambda_dot: (y_dot / b) lambda - c w_dot."""
    for n in range(Ae.N):
        rl[n] = (kin[0] / Ae.b[j]) * lam_j[n] - kin[5] * Ae.c_vec[n]


@njit(cache=True)
def _section_loads(Ae, AI, j, R, kin, lam_j, F, M, info, a1y, a1z):
    """Eq. 13-16 of strip j for its relative motion kin (_section) and inflow lam_j (N,): per-length F, M (3,)
    in B; info = (y_dot, z_dot, alpha, lambda_0, lift)."""
    b, d, rho = Ae.b[j], Ae.d[j], Ae.rho
    yd, zd, ad, zdd, add = kin[0], kin[1], kin[2], kin[3], kin[4]
    l0 = 0.0
    for n in range(Ae.N):
        l0 += 0.5 * Ae.b_vec[n] * lam_j[n]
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
    phi = np.arctan2(zd, yd)
    cp = np.cos(phi)
    sp = np.sin(phi)
    sf = Ae.span_factor[j]
    for i in range(3):
        wy = R[i, 1]
        wz = R[i, 2]
        a1y[i] = cp * wy + sp * wz
        a1z[i] = -sp * wy + cp * wz
        # Eq. 16: {0, d_ra, l_ra} and {m_ra, 0, 0} in a1
        F[i] = sf * l_ra * a1z[i] + sf * Ae.drag * d_mc * a1y[i]
        M[i] = sf * m_ra * R[i, 0]
    info[0] = yd
    info[1] = zd
    info[2] = np.arctan2(-zd, yd)
    info[3] = l0
    info[4] = l_ra


@njit(cache=True)
def _strip(Ae, AI, j, R, p, v, om, acc, omd, lam_j, t, fr, up, fw, xb, F, M, rl, info, a1y, a1z):
    """Eq. 13-16 and Eq. 14 (without A lambda_dot) of strip j at motion (R, p, v, om, acc, omd) and inflow
    lam_j (N,): per-length F, M (3,) in B, rl (N,); info = (y_dot, z_dot, alpha, lambda_0, lift)."""
    kin = _section(Ae, AI, j, R, p, v, om, acc, omd, t, fr, up, fw, xb)
    _section_loads(Ae, AI, j, R, kin, lam_j, F, M, info, a1y, a1z)
    _inflow_rows(Ae, j, kin, lam_j, rl)


@njit(cache=True)
def strip_loads(Ae, AI, S, lam, t, C_BG, P_B):
    """Update S.(ydot, zdot, alpha, lam0, lift, a1_y, a1_z, F, M, r_lam) given the motion in S, the inflow
    lambda (ns, N), the time and B's attitude and position in G: Eq. 13-16 per strip, and Eq. 14 without A lambda_dot.
    With zero accelerations in S these are the parts `linear_loads` completes."""
    fr, up, fw, xb = _air(Ae, AI, C_BG, P_B, t)
    info = np.empty(5)
    for j in range(Ae.n_strips):
        _strip(Ae, AI, j, S.R[j], S.p[j], S.v[j], S.om[j], S.acc[j], S.omd[j], lam[j], t, fr, up, fw, xb,
               S.F[j], S.M[j], S.r_lam[j], info, S.a1_y[j], S.a1_z[j])
        S.ydot[j] = info[0]
        S.zdot[j] = info[1]
        S.alpha[j] = info[2]
        S.lam0[j] = info[3]
        S.lift[j] = info[4]


@njit(cache=True)
def sensitivities(Ae, AI, S, lam, t, C_BG, P_B, D):
    """Update D (ns, 6 + N, 12): derivatives of each strip's (F, M, Eq. 14 rows) with respect to its frame's
    rotation theta (R -> exp(theta^) R), its position, velocity and angular velocity (3 each), by central
    differences of `_strip` (what the iteration matrix needs of the loads' dependence on the motion:
    the aerodynamic stiffness through the pitch of the section, and the damping)."""
    fr, up, fw, xb = _air(Ae, AI, C_BG, P_B, t)
    N = Ae.N
    info = np.empty(5)
    a1 = np.empty(3)
    a2 = np.empty(3)
    Fp = np.empty(3)
    Mp = np.empty(3)
    Fm = np.empty(3)
    Mm = np.empty(3)
    rp = np.empty(N)
    rm = np.empty(N)
    for j in range(Ae.n_strips):
        for c in range(12):
            grp = c // 3
            i = c % 3
            if grp == 1 and Ae.gust[0] == 0.0 and AI.turb.shape[0] == 0:
                D[j, :, c] = 0.0  # the loads depend on position only through a gust or turbulence
                continue
            hv = 1e-6 * max(1.0, Ae.U) if grp == 2 else 1e-6
            for sgn in range(2):
                e = hv if sgn == 0 else -hv
                R = S.R[j].copy()
                p = S.p[j].copy()
                v = S.v[j].copy()
                om = S.om[j].copy()
                if grp == 0:
                    # rotate every axis about B's axis i by e (exact rotation)
                    ce = np.cos(e)
                    se_ = np.sin(e)
                    k1 = (i + 1) % 3
                    k2 = (i + 2) % 3
                    for col in range(3):
                        x1 = S.R[j, k1, col]
                        x2 = S.R[j, k2, col]
                        R[k1, col] = ce * x1 - se_ * x2
                        R[k2, col] = se_ * x1 + ce * x2
                elif grp == 1:
                    p[i] += e
                elif grp == 2:
                    v[i] += e
                else:
                    om[i] += e
                if sgn == 0:
                    _strip(Ae, AI, j, R, p, v, om, S.acc[j], S.omd[j], lam[j], t, fr, up, fw, xb, Fp, Mp, rp, info, a1, a2)
                else:
                    _strip(Ae, AI, j, R, p, v, om, S.acc[j], S.omd[j], lam[j], t, fr, up, fw, xb, Fm, Mm, rm, info, a1, a2)
            for k in range(3):
                D[j, k, c] = (Fp[k] - Fm[k]) / (2.0 * hv)
                D[j, 3 + k, c] = (Mp[k] - Mm[k]) / (2.0 * hv)
            for n in range(N):
                D[j, 6 + n, c] = (rp[n] - rm[n]) / (2.0 * hv)


@njit(cache=True)
def _solve_small(S, r, x):
    """x = S^-1 r for one strip's N x N inflow block (Gaussian elimination, partial pivoting; N <= 10).
    S and r are overwritten."""
    N = r.shape[0]
    for k in range(N):
        piv = k
        for i in range(k + 1, N):
            if abs(S[i, k]) > abs(S[piv, k]):
                piv = i
        if piv != k:
            for c in range(N):
                S[k, c], S[piv, c] = S[piv, c], S[k, c]
            r[k], r[piv] = r[piv], r[k]
        for i in range(k + 1, N):
            f = S[i, k] / S[k, k]
            for c in range(k, N):
                S[i, c] -= f * S[k, c]
            r[i] -= f * r[k]
    for k in range(N - 1, -1, -1):
        s = r[k]
        for c in range(k + 1, N):
            s -= S[k, c] * x[c]
        x[k] = s / S[k, k]


@njit(cache=True)
def _unpack_motion(m, mw):
    """mw (8, 3) = the packed strip motion m (24,): R (rows 0-2), p, v, acc, om, omd."""
    for r in range(3):
        for c in range(3):
            mw[r, c] = m[_MR + 3 * r + c]
    for i in range(3):
        mw[3, i] = m[_MP + i]
        mw[4, i] = m[_MV + i]
        mw[5, i] = m[_MA + i]
        mw[6, i] = m[_MW + i]
        mw[7, i] = m[_MWD + i]


@njit(cache=True)
def _section_of(Ae, AI, j, mw, t, fr, up, fw, xb, kin):
    """kin (6,) = _section of strip j at the unpacked motion mw (_unpack_motion)."""
    k = _section(Ae, AI, j, mw[0:3], mw[3], mw[4], mw[6], mw[5], mw[7], t, fr, up, fw, xb)
    for i in range(6):
        kin[i] = k[i]


@njit(cache=True)
def _advance_strip(Ae, AI, j, R, kin, lam_b, lamd_b, a_b, coeffs, L, lam, lamd, a, Sw, rw, rl, info, F, M, a1, a2):
    """Strip j advanced over one step at relative motion kin (6,) (_section) in frame R from its committed
    inflow (lam_b, lamd_b, a_b): Eq. 14 solved for lambda_dot with the generalized-alpha recursion for
    first-order unknowns (lambda = lambda_pred + g' lambda_dot), then Eq. 13-16 at the new lambda.  Update L
    (6,) (force, moment per length in B) and lam, lamd, a (N,).  The motion enters only through kin and R."""
    N = Ae.N
    h, g, af, am = coeffs[0], coeffs[1], coeffs[2], coeffs[3]
    gp = h * g * (1.0 - af) / (1.0 - am)
    for n in range(N):
        lam[n] = lam_b[n] + h * (1.0 - g) * a_b[n] + h * g * (af * lamd_b[n] - am * a_b[n]) / (1.0 - am)
    _inflow_rows(Ae, j, kin, lam, rl)
    yb = gp * kin[0] / Ae.b[j]
    for n in range(N):
        for c in range(N):
            Sw[n, c] = Ae.A[n, c]
        Sw[n, n] += yb
        rw[n] = -rl[n]
    _solve_small(Sw, rw, lamd)
    for n in range(N):
        lam[n] += gp * lamd[n]
        a[n] = ((1.0 - af) * lamd[n] + af * lamd_b[n] - am * a_b[n]) / (1.0 - am)
    _section_loads(Ae, AI, j, R, kin, lam, F, M, info, a1, a2)
    for i in range(3):
        L[i] = F[i]
        L[3 + i] = M[i]


@njit(cache=True)
def _inflow_trial_strip(Ae, AI, j, m, lam_b, lamd_b, a_b, coeffs, t, fr, up, fw, xb, L, lam, lamd, a, Sw, rw, rl, info,
                        F, M, a1, a2, mw, kin):
    """Strip j advanced over one step at packed motion m (24,) (_advance_strip).  mw (8, 3), kin (6,): work
    rows for the unpacked motion and its relative motion (left holding them)."""
    _unpack_motion(m, mw)
    _section_of(Ae, AI, j, mw, t, fr, up, fw, xb, kin)
    _advance_strip(Ae, AI, j, mw[0:3], kin, lam_b, lamd_b, a_b, coeffs, L, lam, lamd, a, Sw, rw, rl, info, F, M, a1, a2)


@njit(cache=True)
def inflow_step(Ae, AI, m0, lam_b, lamd_b, a_b, coeffs, t, C_BG, P_B, S, lam, lamd, a):
    """One trial of the aero side's step at strip motion m0 (ns, 24) from the committed inflow (lam_b, lamd_b,
    a_b) (ns, N): update lam, lamd, a (ns, N) (Eq. 14 with the generalized-alpha recursion, as
    inflow_linearization's unperturbed trial) and S (motion and every per-strip result at the new lambda)."""
    fr, up, fw, xb = _air(Ae, AI, C_BG, P_B, t)
    N = Ae.N
    Sw = np.empty((N, N))
    rw = np.empty(N)
    rl = np.empty(N)
    info = np.empty(5)
    F = np.empty(3)
    M = np.empty(3)
    a1 = np.empty(3)
    a2 = np.empty(3)
    L = np.empty(6)
    mw = np.empty((8, 3))
    kin = np.empty(6)
    for j in range(Ae.n_strips):
        _inflow_trial_strip(Ae, AI, j, m0[j], lam_b[j], lamd_b[j], a_b[j], coeffs, t, fr, up, fw, xb, L, lam[j], lamd[j],
                            a[j], Sw, rw, rl, info, F, M, a1, a2, mw, kin)
        for r in range(3):
            for c in range(3):
                S.R[j, r, c] = m0[j, _MR + 3 * r + c]
        for i in range(3):
            S.p[j, i] = m0[j, _MP + i]
            S.v[j, i] = m0[j, _MV + i]
            S.acc[j, i] = m0[j, _MA + i]
            S.om[j, i] = m0[j, _MW + i]
            S.omd[j, i] = m0[j, _MWD + i]
    S.lam[:] = lam
    strip_loads(Ae, AI, S, lam, t, C_BG, P_B)


@njit(cache=True)
def inflow_linearization(Ae, AI, m0, lam_b, lamd_b, a_b, coeffs, t, C_BG, P_B, fd_step, L0, J, lam, lamd, a):
    """The aero side of the partitioned coupling: update L0 (ns, 6), the loads of a trial step at strip motion
    m0 (ns, 24) from the committed inflow (lam_b, lamd_b, a_b) (ns, N), J (ns, 6, 24) their derivatives with
    respect to the motion with the inflow's exact response included, and lam, lamd, a (ns, N) of that trial.
    coeffs = (h, g, af, am).

    A strip's step depends on its motion m only through the six scalars kappa = (y_dot, z_dot, alpha_dot,
    z_ddot, alpha_ddot, w_dot) of its motion relative to the air (_section), and directly on its frame R
    (the directions the loads act along, _section_loads).  So J = dL/dkappa dkappa/dm + dL/dR|kappa:
    forward differences (step fd_step max(|x|, 1) per component) of the whole step with its inflow solve
    over the 6 kappa, of _section alone over the 24 motion components, and of _section_loads alone over the
    9 entries of R, instead of the whole step over all 24 (6 inflow solves per strip instead of 22)."""
    fr, up, fw, xb = _air(Ae, AI, C_BG, P_B, t)
    N = Ae.N
    Sw = np.empty((N, N))
    rw = np.empty(N)
    rl = np.empty(N)
    info = np.empty(5)
    F = np.empty(3)
    M = np.empty(3)
    a1 = np.empty(3)
    a2 = np.empty(3)
    Lp = np.empty(6)
    lp = np.empty(N)
    ldp = np.empty(N)
    ap = np.empty(N)
    mp = np.empty(24)
    mw = np.empty((8, 3))
    mwp = np.empty((8, 3))
    k0 = np.empty(6)
    kp = np.empty(6)
    Rp = np.empty((3, 3))
    dLk = np.empty((6, 6))  # dL / dkappa
    dK = np.empty((6, 24))  # dkappa / dm
    # kappa depends on the position only through a gust or turbulence: those columns are zero otherwise
    moves = Ae.gust[0] != 0.0 or AI.turb.shape[0] > 0
    for j in range(Ae.n_strips):
        _inflow_trial_strip(Ae, AI, j, m0[j], lam_b[j], lamd_b[j], a_b[j], coeffs, t, fr, up, fw, xb, L0[j], lam[j],
                            lamd[j], a[j], Sw, rw, rl, info, F, M, a1, a2, mw, k0)
        R = mw[0:3]
        # each difference perturbs one entry of a copy and puts it back
        for i in range(6):
            kp[i] = k0[i]
        for q in range(6):
            hq = fd_step * max(abs(k0[q]), 1.0)
            kp[q] = k0[q] + hq
            _advance_strip(Ae, AI, j, R, kp, lam_b[j], lamd_b[j], a_b[j], coeffs, Lp, lp, ldp, ap, Sw, rw, rl, info,
                           F, M, a1, a2)
            kp[q] = k0[q]
            for r in range(6):
                dLk[r, q] = (Lp[r] - L0[j, r]) / hq
        for k in range(24):
            mp[k] = m0[j, k]
        for c in range(24):
            if c >= _MP and c < _MP + 3 and not moves:
                for q in range(6):
                    dK[q, c] = 0.0
                continue
            hc = fd_step * max(abs(m0[j, c]), 1.0)
            mp[c] = m0[j, c] + hc
            _unpack_motion(mp, mwp)
            mp[c] = m0[j, c]
            _section_of(Ae, AI, j, mwp, t, fr, up, fw, xb, kp)
            for q in range(6):
                dK[q, c] = (kp[q] - k0[q]) / hc
        for r in range(6):
            for c in range(24):
                s = 0.0
                for q in range(6):
                    s += dLk[r, q] * dK[q, c]
                J[j, r, c] = s
        # the frame's own part: lambda and kappa held, the loads' directions move
        for k in range(3):
            for i in range(3):
                Rp[k, i] = R[k, i]
        for c in range(9):
            hc = fd_step * max(abs(m0[j, _MR + c]), 1.0)
            Rp[c // 3, c % 3] = R[c // 3, c % 3] + hc
            _section_loads(Ae, AI, j, Rp, k0, lam[j], F, M, info, a1, a2)
            Rp[c // 3, c % 3] = R[c // 3, c % 3]
            for i in range(3):
                J[j, i, _MR + c] += (F[i] - L0[j, i]) / hc
                J[j, 3 + i, _MR + c] += (M[i] - L0[j, 3 + i]) / hc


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
    rho = Ae.rho
    omd = np.empty(3)
    fs = np.empty((Ae.n_strips, 3))
    ms = np.empty((Ae.n_strips, 3))
    for j in range(Ae.n_strips):
        b, d = Ae.b[j], Ae.d[j]
        prb2 = np.pi * rho * b * b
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
                b=np.zeros(0), d=np.zeros(0), drag=1.0, rho=0.0, U=0.0, freestream=0.0, A=np.zeros((1, 1)), b_vec=np.zeros(1), c_vec=np.zeros(1),
                gust=np.zeros(3), flap_mask=np.zeros((0, 0), np.bool_), flap_T=np.zeros((0, 7)))


def no_inputs() -> AeroInputs:
    return AeroInputs(wind=np.zeros(3), deflection=np.zeros((0, 2)), turb=np.zeros(0), turb_t0=0.0, turb_dt=1.0,
                      **no_linearization())


def no_linearization() -> dict:
    return dict(lin_active=False, lin_L0=np.zeros((0, 6)), lin_J=np.zeros((0, 6, 24)), lin_m0=np.zeros((0, 24)))


@njit(cache=True)
def pack(S, j, acc, omd, out):
    """out (24,) = strip j's motion packed as aero.partitioned.MOTION_FIELDS, with accelerations acc, omd."""
    for r in range(3):
        for c in range(3):
            out[_MR + 3 * r + c] = S.R[j, r, c]
    for i in range(3):
        out[_MP + i] = S.p[j, i]
        out[_MV + i] = S.v[j, i]
        out[_MA + i] = acc[i]
        out[_MW + i] = S.om[j, i]
        out[_MWD + i] = omd[i]


@njit(cache=True)
def linearized_loads(AI, S):
    """Update S.F, S.M (per length, in B) = L0 + J (m - m0) at the strips' motion in S (zero-x accelerations);
    returns the largest first-order change through the non-acceleration components relative to the
    largest load (what the drift guard of the linearized coupling watches)."""
    m = np.empty(24)
    big = 1e-300
    first = 0.0
    for j in range(S.F.shape[0]):
        pack(S, j, S.acc[j], S.omd[j], m)
        for r in range(6):
            big = max(big, abs(AI.lin_L0[j, r]))
            tot = AI.lin_L0[j, r]
            nl = 0.0
            for c in range(24):
                dv = AI.lin_J[j, r, c] * (m[c] - AI.lin_m0[j, c])
                tot += dv
                if c < _MA or (c >= _MW and c < _MWD):
                    nl += dv
            first = max(first, abs(nl))
            if r < 3:
                S.F[j, r] = tot
            else:
                S.M[j, r - 3] = tot
    return first / big
