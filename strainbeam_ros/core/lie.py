"""Batched SE(3) helpers for arrays of frames and twists (ordered (omega; v)).

The exponential of one element's twist, its left Jacobian and the rate of its spatial
twist live in the compiled step (step/se3.py); these are the numpy conveniences the rest
of the code (frames of members, tests) uses on whole arrays.
"""
from __future__ import annotations

import numpy as np


def hat(xi: np.ndarray) -> np.ndarray:
    """(..., 6) twist (omega, v) -> (..., 4, 4) se(3) matrix."""
    xi = np.asarray(xi, dtype=float)
    out = np.zeros(xi.shape[:-1] + (4, 4))
    wx, wy, wz = xi[..., 0], xi[..., 1], xi[..., 2]
    out[..., 0, 1] = -wz
    out[..., 0, 2] = wy
    out[..., 1, 0] = wz
    out[..., 1, 2] = -wx
    out[..., 2, 0] = -wy
    out[..., 2, 1] = wx
    out[..., 0:3, 3] = xi[..., 3:6]
    return out


def vee(X: np.ndarray) -> np.ndarray:
    """(..., 4, 4) se(3) matrix -> (..., 6) twist (omega, v)."""
    return np.stack(
        [X[..., 2, 1], X[..., 0, 2], X[..., 1, 0], X[..., 0, 3], X[..., 1, 3], X[..., 2, 3]],
        axis=-1,
    )


def skew(w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1] = -w[..., 2]
    out[..., 0, 2] = w[..., 1]
    out[..., 1, 0] = w[..., 2]
    out[..., 1, 2] = -w[..., 0]
    out[..., 2, 0] = -w[..., 1]
    out[..., 2, 1] = w[..., 0]
    return out


def se3_inv(G: np.ndarray) -> np.ndarray:
    R = G[..., 0:3, 0:3]
    p = G[..., 0:3, 3]
    out = np.zeros_like(G)
    Rt = np.swapaxes(R, -1, -2)
    out[..., 0:3, 0:3] = Rt
    out[..., 0:3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    out[..., 3, 3] = 1.0
    return out


def rotation_matrix(sweep: float, dihedral: float, pitch: float) -> np.ndarray:
    """Root orientation of a member in B: yaw (sweep, about -B_z: positive sweeps the
    member aft), then roll (dihedral, about the member's w_y: positive raises it), then
    pitch (about the member's w_x: positive raises the leading edge).

    Columns are w_x, w_y, w_z resolved in B.
    """
    def rx(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    return rz(-sweep) @ ry(-dihedral) @ rx(pitch)
