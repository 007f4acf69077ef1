"""The one place where the paper's frames become ROS frames (REP-103).

Paper (Su & Cesnik II.A): B_x along the right wing, B_y forward, B_z up.
REP-103 body frame: x forward, y left, z up.  So x_ros = B_y, y_ros = -B_x, z_ros = B_z,
a proper rotation.  The global frame G of the paper is mapped the same way to the ROS
world frame.  Frame ids: `<prefix>world` (G), `<prefix>body` (B), node poses in `world`.
No rclpy here: the conversions are plain numpy and tested on their own.
"""
from __future__ import annotations

import numpy as np

R_ROS_PAPER = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

WORLD_FRAME = "world"
BODY_FRAME = "body"


def vector_to_ros(v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors in the paper's axes -> REP-103 axes."""
    return np.asarray(v, float) @ R_ROS_PAPER.T


def rotation_to_ros(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation of a frame whose axes are given in paper axes -> same physical frame in ROS axes.

    The frame itself is re-labelled too, so that a node frame aligned with B reads as identity:
    R_ros = R_rp R R_rp^T."""
    return R_ROS_PAPER @ np.asarray(R, float) @ R_ROS_PAPER.T


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (x, y, z, w), w >= 0 (Shepperd's method)."""
    R = np.asarray(R, float)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for i, m in enumerate(flat):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        if tr > 0:
            s = 2.0 * np.sqrt(1.0 + tr)
            q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
        elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
            s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
        elif m[1, 1] > m[2, 2]:
            s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
        q = np.asarray(q)
        out[i] = q if q[3] >= 0 else -q
    return out.reshape(R.shape[:-2] + (4,))


def sim_time(t: float) -> tuple[int, int]:
    """Simulated seconds -> (sec, nanosec) from integer nanoseconds (no float drift in stamps)."""
    ns = int(round(t * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000


def vector_from_ros(v: np.ndarray) -> np.ndarray:
    """Inverse of vector_to_ros (exact: the map only permutes and negates components)."""
    return np.asarray(v, float) @ R_ROS_PAPER


def rotation_from_ros(R: np.ndarray) -> np.ndarray:
    """Inverse of rotation_to_ros (exact)."""
    return R_ROS_PAPER.T @ np.asarray(R, float) @ R_ROS_PAPER
