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
# the names of G and B (parameter `frame_names`): the project's, or REP-105's (odom: the inertial frame the
# run starts in, which does not drift here; base_link: the body)
FRAME_NAMES = {"world": (WORLD_FRAME, BODY_FRAME), "rep105": ("odom", "base_link")}


def frame_ids(prefix: str = "", names: str = "world") -> tuple[str, str]:
    """(G's frame id, B's frame id): `<prefix>world`, `<prefix>body`, or with names="rep105"
    `<prefix>odom`, `<prefix>base_link`."""
    if names not in FRAME_NAMES:
        raise ValueError(f"frame names must be one of {', '.join(FRAME_NAMES)}, got {names!r}")
    world, body = FRAME_NAMES[names]
    return prefix + world, prefix + body


def known_frames(prefix: str, members=(), names: str = "world") -> list[str]:
    """The frame ids this model's messages use: G's and B's (frame_ids) and the lifting members' names
    (aero/state's frame_id, as published: without the prefix)."""
    return [*frame_ids(prefix, names), *members]


def frame_error(frame_id: str, prefix: str, members=(), accepted=None, names: str = "world") -> str | None:
    """Why `frame_id` cannot be taken for a command given in one of the `accepted` frame ids (default: G's),
    or None.  An empty frame id means the first accepted frame (ROS's default header)."""
    accepted = [frame_ids(prefix, names)[0]] if accepted is None else [prefix + a for a in accepted]
    if not frame_id or frame_id in accepted:
        return None
    known = known_frames(prefix, members, names)
    want = " or ".join(repr(a) for a in accepted)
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

    Shepperd's method: per matrix the largest of (trace, R_xx, R_yy, R_zz) picks which of the four
    vectors 4 q_c q (q_c the largest component) to normalize, so nothing divides by a small number.
    All four are formed for every matrix at once (a few whole-array operations: this runs for every
    node at every published step)."""
    R = np.asarray(R, float)
    m = R.reshape(-1, 3, 3)
    n = m.shape[0]
    f = m.reshape(n, 9).T  # rows r00 r01 r02 r10 r11 r12 r20 r21 r22
    d = f[[0, 0, 4, 8]]
    d[0] += f[4] + f[8]  # (trace, r00, r11, r22)
    V = np.empty((4, 4, n))  # case, component, matrix
    V[0, 0] = V[1, 3] = f[7] - f[5]
    V[0, 1] = V[2, 3] = f[2] - f[6]
    V[0, 2] = V[3, 3] = f[3] - f[1]
    V[1, 1] = V[2, 0] = f[1] + f[3]
    V[1, 2] = V[3, 0] = f[2] + f[6]
    V[2, 2] = V[3, 1] = f[5] + f[7]
    V[0, 3] = 1.0 + d[0]
    V[1, 0] = 1.0 + 2.0 * d[1] - d[0]
    V[2, 1] = 1.0 + 2.0 * d[2] - d[0]
    V[3, 2] = 1.0 + 2.0 * d[3] - d[0]
    out = V[np.argmax(d, axis=0), :, np.arange(n)]  # (n, 4)
    out /= np.sqrt(np.einsum("ij,ij->i", out, out))[:, None]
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
