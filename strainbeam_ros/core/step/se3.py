"""SE(3) of one constant-strain element, scalar and allocation-free (compiled).

A constant-strain element is a constant twist per unit length xi = (kappa; 1 + eps_x, 0, 0)
(paper Eq. 2), so the frame along it is exactly H(s0 + sigma) = H(s0) exp(sigma xi^).
Twists are ordered (omega; v).  Everything here acts on 6-vectors and 4x4 frames:

* `exp_left_jacobian`: closed-form exp(x^) and the left Jacobian J_l(x), with
  exp((x + dx)^) = exp((J_l dx)^) exp(x^) (Barfoot's SE(3) Q block);
* `jl_rate`: d/dt [J_l(x(t)) x_dot] at x_ddot = 0, i.e. the directional derivative
  D(J_l(x) y)[y] with y = x_dot, from J_l(x) y = sum_k ad_x^k y / (k+1)!:
  T_{k+1} = ad_x T_k + ad_y ad_x^k y (T_1 = ad_y y = 0), f = sum_k T_k / (k+1)!.
  It is the time rate of the element's spatial twist E_dot E^-1 that the J_dot eps_dot
  term of Eq. 9 needs (the 12x12 Van Loan series it replaces cost 70 % of the flops).
  The series is summed until its terms fall below round-off: ad_x has the rotation's
  eigenvalues +-i|phi|, so a fraction of a radian per element takes 10-16 terms.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def cross_into(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def ad(a, b, out):
    """out = ad_a b = (w_a x w_b; w_a x v_b + v_a x w_b)."""
    c0, c1, c2 = cross_into(a[0], a[1], a[2], b[0], b[1], b[2])
    d0, d1, d2 = cross_into(a[0], a[1], a[2], b[3], b[4], b[5])
    e0, e1, e2 = cross_into(a[3], a[4], a[5], b[0], b[1], b[2])
    out[0] = c0
    out[1] = c1
    out[2] = c2
    out[3] = d0 + e0
    out[4] = d1 + e1
    out[5] = d2 + e2


@njit(cache=True, inline="always")
def Ad(G, y, out):
    """out = Ad_G y for a frame G = (R, p): (R w; R v + p x R w)."""
    w0 = G[0, 0] * y[0] + G[0, 1] * y[1] + G[0, 2] * y[2]
    w1 = G[1, 0] * y[0] + G[1, 1] * y[1] + G[1, 2] * y[2]
    w2 = G[2, 0] * y[0] + G[2, 1] * y[1] + G[2, 2] * y[2]
    v0 = G[0, 0] * y[3] + G[0, 1] * y[4] + G[0, 2] * y[5]
    v1 = G[1, 0] * y[3] + G[1, 1] * y[4] + G[1, 2] * y[5]
    v2 = G[2, 0] * y[3] + G[2, 1] * y[4] + G[2, 2] * y[5]
    c0, c1, c2 = cross_into(G[0, 3], G[1, 3], G[2, 3], w0, w1, w2)
    out[0] = w0
    out[1] = w1
    out[2] = w2
    out[3] = v0 + c0
    out[4] = v1 + c1
    out[5] = v2 + c2


@njit(cache=True)
def so3_coefficients(t):
    """sin t/t, (1-cos t)/t^2, (t-sin t)/t^3, (t^2+2cos t-2)/(2t^4), (2t-3sin t+t cos t)/(2t^5);
    series below t = 1e-2, where the closed forms lose digits."""
    t2 = t * t
    if t < 1e-2:
        return (1.0 - t2 / 6.0 + t2 * t2 / 120.0, 0.5 - t2 / 24.0 + t2 * t2 / 720.0,
                1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, 1.0 / 24.0 - t2 / 720.0 + t2 * t2 / 40320.0,
                1.0 / 120.0 - t2 / 2520.0 + t2 * t2 / 120960.0)
    s = np.sin(t)
    c = np.cos(t)
    return (s / t, (1.0 - c) / t2, (t - s) / (t2 * t), (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2),
            (2.0 * t - 3.0 * s + t * c) / (2.0 * t2 * t2 * t))


@njit(cache=True, inline="always")
def exp_left_jacobian(x, E, J, scr):
    """E = exp(x^) (4, 4) and J = J_l(x) (6, 6) for a twist x = (phi; rho), in closed form (scr unused,
    kept for the callers' scratch layout).  With P = phi^, s = phi . rho, w = phi x rho, the products of
    skew matrices in Barfoot's Q collapse (skew(a) skew(b) = b a^T - (a . b) I, phi^T phi^ = 0):
        Q = rho^/2 + c (rho phi^T + phi rho^T - 2 s I - s P) + d (w phi^T - phi w^T + s P) - 2 e s P^2."""
    p0, p1, p2 = x[0], x[1], x[2]
    r0, r1, r2 = x[3], x[4], x[5]
    theta = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    a, b, c, d, e = so3_coefficients(theta)
    s = p0 * r0 + p1 * r1 + p2 * r2
    w0, w1, w2 = cross_into(p0, p1, p2, r0, r1, r2)
    t2 = theta * theta
    # P and P^2 = phi phi^T - theta^2 I, row by row
    P00, P01, P02 = 0.0, -p2, p1
    P10, P11, P12 = p2, 0.0, -p0
    P20, P21, P22 = -p1, p0, 0.0
    phi = (p0, p1, p2)
    rho = (r0, r1, r2)
    wv = (w0, w1, w2)
    Pm = ((P00, P01, P02), (P10, P11, P12), (P20, P21, P22))
    Rh = ((0.0, -r2, r1), (r2, 0.0, -r0), (-r1, r0, 0.0))
    for i in range(3):
        for j in range(3):
            eye = 1.0 if i == j else 0.0
            P2ij = phi[i] * phi[j] - t2 * eye
            Pij = Pm[i][j]
            E[i, j] = eye + a * Pij + b * P2ij
            js = eye + b * Pij + c * P2ij
            J[i, j] = js
            J[3 + i, 3 + j] = js
            J[i, 3 + j] = 0.0
            J[3 + i, j] = (0.5 * Rh[i][j] + c * (rho[i] * phi[j] + phi[i] * rho[j] - 2.0 * s * eye - s * Pij)
                           + d * (wv[i] * phi[j] - phi[i] * wv[j] + s * Pij) - 2.0 * e * s * P2ij)
    for i in range(3):
        E[i, 3] = J[i, 0] * r0 + J[i, 1] * r1 + J[i, 2] * r2
        E[3, i] = 0.0
    E[3, 3] = 1.0


@njit(cache=True, inline="always")
def _ad_t(a0, a1, a2, a3, a4, a5, b0, b1, b2, b3, b4, b5):
    c0, c1, c2 = cross_into(a0, a1, a2, b0, b1, b2)
    d0, d1, d2 = cross_into(a0, a1, a2, b3, b4, b5)
    e0, e1, e2 = cross_into(a3, a4, a5, b0, b1, b2)
    return c0, c1, c2, d0 + e0, d1 + e1, d2 + e2


@njit(cache=True, inline="always")
def jl_rate(x, y, out):
    """out = D(J_l(x) y)[y]: the rate of the spatial twist J_l(x) x_dot of exp(x(t)^) for
    x_dot = y, x_ddot = 0 (module docstring)."""
    x0, x1, x2, x3, x4, x5 = x[0], x[1], x[2], x[3], x[4], x[5]
    y0, y1, y2, y3, y4, y5 = y[0], y[1], y[2], y[3], y[4], y[5]
    u0, u1, u2, u3, u4, u5 = y0, y1, y2, y3, y4, y5
    T0 = T1 = T2 = T3 = T4 = T5 = 0.0
    o0 = o1 = o2 = o3 = o4 = o5 = 0.0
    scale = max(abs(y0), abs(y1), abs(y2), abs(y3), abs(y4), abs(y5))
    xs = max(1e-3, abs(x0), abs(x1), abs(x2), abs(x3), abs(x4), abs(x5))
    if scale > 0.0:
        tol = 1e-17 * scale * scale * xs
        fact = 1.0  # (k+1)!
        for k in range(1, 40):
            # T_k = ad_x T_{k-1} + ad_y u_{k-1},  u_k = ad_x u_{k-1}
            a0, a1, a2, a3, a4, a5 = _ad_t(x0, x1, x2, x3, x4, x5, T0, T1, T2, T3, T4, T5)
            b0, b1, b2, b3, b4, b5 = _ad_t(y0, y1, y2, y3, y4, y5, u0, u1, u2, u3, u4, u5)
            T0, T1, T2, T3, T4, T5 = a0 + b0, a1 + b1, a2 + b2, a3 + b3, a4 + b4, a5 + b5
            u0, u1, u2, u3, u4, u5 = _ad_t(x0, x1, x2, x3, x4, x5, u0, u1, u2, u3, u4, u5)
            fact *= (k + 1)
            inv = 1.0 / fact
            o0 += T0 * inv
            o1 += T1 * inv
            o2 += T2 * inv
            o3 += T3 * inv
            o4 += T4 * inv
            o5 += T5 * inv
            size = max(abs(T0), abs(T1), abs(T2), abs(T3), abs(T4), abs(T5),
                       scale * max(abs(u0), abs(u1), abs(u2), abs(u3), abs(u4), abs(u5))) * inv
            if k > 2 and size < tol:
                break
    out[0] = o0
    out[1] = o1
    out[2] = o2
    out[3] = o3
    out[4] = o4
    out[5] = o5
