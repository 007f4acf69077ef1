"""Body-frame kinematics: quaternion zeta (w, x, y, z) taking B to G, and position P_B (Eq. 17).

zeta_dot = -1/2 Omega_zeta(beta) zeta and P_B_dot = C^GB v_B are advanced over a
step with the step's mid-point body velocity as an exact rotation, which keeps
|zeta| = 1 and is second-order accurate, matching the structural integrator.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """C^GB from a unit quaternion (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    C = np.empty((3, 3))
    C[0, 0] = 1 - 2 * (y * y + z * z)
    C[0, 1] = 2 * (x * y - w * z)
    C[0, 2] = 2 * (x * z + w * y)
    C[1, 0] = 2 * (x * y + w * z)
    C[1, 1] = 1 - 2 * (x * x + z * z)
    C[1, 2] = 2 * (y * z - w * x)
    C[2, 0] = 2 * (x * z - w * y)
    C[2, 1] = 2 * (y * z + w * x)
    C[2, 2] = 1 - 2 * (x * x + y * y)
    return C


@njit(cache=True)
def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a[0], a[1], a[2], a[3]
    bw, bx, by, bz = b[0], b[1], b[2], b[3]
    out = np.empty(4)
    out[0] = aw * bw - ax * bx - ay * by - az * bz
    out[1] = aw * bx + ax * bw + ay * bz - az * by
    out[2] = aw * by - ax * bz + ay * bw + az * bx
    out[3] = aw * bz + ax * by - ay * bx + az * bw
    return out


@njit(cache=True)
def quat_from_rotvec(phi: np.ndarray) -> np.ndarray:
    ang = np.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    out = np.empty(4)
    if ang < 1e-12:
        s = 1.0 / np.sqrt(1 + 0.25 * ang * ang)
        out[0] = s
        for i in range(3):
            out[1 + i] = 0.5 * phi[i] * s
        return out
    out[0] = np.cos(0.5 * ang)
    for i in range(3):
        out[1 + i] = np.sin(0.5 * ang) * phi[i] / ang
    return out


@njit(cache=True)
def advance_pose(zeta: np.ndarray, P_B: np.ndarray, beta0: np.ndarray, beta1: np.ndarray, dt: float):
    """One step of zeta_dot = -1/2 Omega(beta) zeta, P_B_dot = C^GB v_B with mid-point beta."""
    v_mid = 0.5 * (beta0[0:3] + beta1[0:3])
    w_mid = 0.5 * (beta0[3:6] + beta1[3:6])
    half = quat_multiply(zeta, quat_from_rotvec(0.5 * dt * w_mid))
    zeta1 = quat_multiply(zeta, quat_from_rotvec(dt * w_mid))
    zeta1 /= np.sqrt(np.sum(zeta1 * zeta1))
    P1 = P_B + dt * (quat_to_matrix(half) @ v_mid)
    return zeta1, P1
