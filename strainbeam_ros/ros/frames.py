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


def known_frames(prefix: str, members=()) -> list[str]:
    """The frame ids this model's messages use: `<prefix>world` (G), `<prefix>body` (B) and the lifting
    members' names (aero/state's frame_id, as published: without the prefix)."""
    return [prefix + WORLD_FRAME, prefix + BODY_FRAME, *members]


def frame_error(frame_id: str, prefix: str, members=(), accepted=(WORLD_FRAME,)) -> str | None:
    """Why `frame_id` cannot be taken for a command given in one of the `accepted` frames (names without
    the prefix), or None.  An empty frame id means the first accepted frame (ROS's default header)."""
    if not frame_id or frame_id in [prefix + a for a in accepted]:
        return None
    known = known_frames(prefix, members)
    want = " or ".join(repr(prefix + a) for a in accepted)
    if frame_id in known:
        return f"frame {frame_id!r} is not accepted here (give it in {want}, or leave frame_id empty)"
    return f"unknown frame {frame_id!r} (known: {', '.join(known)}; this input takes {want} or an empty frame_id)"


def vector_to_ros(v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors in the paper's axes -> REP-103 axes."""
    return np.asarray(v, float) @ R_ROS_PAPER.T


def rotation_to_ros(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation of a frame whose axes are given in paper axes -> same physical frame in ROS axes.

    The frame itself is re-labelled too, so that a node frame aligned with B reads as identity:
    R_ros = R_rp R R_rp^T."""
    return R_ROS_PAPER @ np.asarray(R, float) @ R_ROS_PAPER.T


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (x, y, z, w), w >= 0.

    Shepperd's method, vectorized: per matrix the largest of (trace, R_xx, R_yy, R_zz) picks the
    well-conditioned formula, so no branch divides by a small number."""
    R = np.asarray(R, float)
    m = R.reshape(-1, 3, 3)
    n = m.shape[0]
    d = np.stack([m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2], m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    case = np.argmax(d, axis=1)
    out = np.empty((n, 4))
    for c in range(4):
        k = np.nonzero(case == c)[0]
        if not k.size:
            continue
        a = m[k]
        if c == 0:
            s = 2.0 * np.sqrt(1.0 + d[k, 0])
            q = [(a[:, 2, 1] - a[:, 1, 2]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s, (a[:, 1, 0] - a[:, 0, 1]) / s, 0.25 * s]
        elif c == 1:
            s = 2.0 * np.sqrt(1.0 + a[:, 0, 0] - a[:, 1, 1] - a[:, 2, 2])
            q = [0.25 * s, (a[:, 0, 1] + a[:, 1, 0]) / s, (a[:, 0, 2] + a[:, 2, 0]) / s, (a[:, 2, 1] - a[:, 1, 2]) / s]
        elif c == 2:
            s = 2.0 * np.sqrt(1.0 + a[:, 1, 1] - a[:, 0, 0] - a[:, 2, 2])
            q = [(a[:, 0, 1] + a[:, 1, 0]) / s, 0.25 * s, (a[:, 1, 2] + a[:, 2, 1]) / s, (a[:, 0, 2] - a[:, 2, 0]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + a[:, 2, 2] - a[:, 0, 0] - a[:, 1, 1])
            q = [(a[:, 0, 2] + a[:, 2, 0]) / s, (a[:, 1, 2] + a[:, 2, 1]) / s, 0.25 * s, (a[:, 1, 0] - a[:, 0, 1]) / s]
        out[k] = np.stack(q, axis=1)
    out[out[:, 3] < 0] *= -1.0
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
