"""REP-103 against poses written out by hand: a frame rolled and pitched, in the paper's axes and in
ROS axes, through both conversions (frames.rotation_to_ros / rotation_from_ros), the messages
(PoseArray, Odometry) and the view's reading of a pose (io.beam_run.section_axes).

Identity and single-axis frames cannot tell R_rp R R_rp^T from R_rp^T R R_rp; this one can."""
import numpy as np
import pytest

from strainbeam_ros.io import beam_run
from strainbeam_ros.ros import frames

from ros_required import require_ros

messages = require_ros("strainbeam_ros.ros.messages")

PHI, THETA = 0.4, 0.25  # roll (left wing up) about the forward axis, then pitch nose-up


def _hand():
    """The body rolled by PHI and pitched nose-up by THETA, written out.

    ROS (x forward, y left, z up): R = Rx(PHI) Ry(-THETA), columns nose, left wing, up.
    Paper (X right wing, Y forward, Z up) of the same frame: w_x = right wing, w_y = nose, w_z = up,
    with a ROS vector (a, b, c) reading (-b, a, c) in paper axes."""
    cf, sf, ct, st = np.cos(PHI), np.sin(PHI), np.cos(THETA), np.sin(THETA)
    nose = np.array([ct, -sf * st, cf * st])
    left = np.array([0.0, cf, sf])
    up = np.array([-st, -sf * ct, cf * ct])
    R_ros = np.column_stack([nose, left, up])
    w_x = np.array([cf, 0.0, -sf])  # right wing: level forward, down by the roll
    w_y = np.array([sf * st, ct, cf * st])  # nose: up by the pitch
    w_z = np.array([sf * ct, -st, cf * ct])
    R_paper = np.column_stack([w_x, w_y, w_z])
    # q = q_x(PHI) q_y(-THETA), (x, y, z, w)
    c1, s1, c2, s2 = np.cos(PHI / 2), np.sin(PHI / 2), np.cos(THETA / 2), np.sin(THETA / 2)
    q_xyzw = np.array([s1 * c2, -c1 * s2, -s1 * s2, c1 * c2])
    return R_paper, R_ros, q_xyzw, (nose, left, up)


def test_hand_written_frames_are_rotations():
    R_paper, R_ros, _, _ = _hand()
    for R in (R_paper, R_ros):
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0)


def test_both_conversions_give_the_hand_written_frame():
    R_paper, R_ros, q, _ = _hand()
    np.testing.assert_allclose(frames.rotation_to_ros(R_paper), R_ros, atol=1e-15)
    np.testing.assert_allclose(frames.rotation_from_ros(R_ros), R_paper, atol=1e-15)
    np.testing.assert_allclose(frames.quaternion_xyzw(frames.rotation_to_ros(R_paper)), q, atol=1e-15)
    # every axis of the frame, as a vector
    for k in range(3):
        np.testing.assert_allclose(frames.vector_to_ros(R_paper[:, k]), frames.rotation_to_ros(R_paper) @
                                   frames.vector_to_ros(np.eye(3)[k]), atol=1e-15)


def test_pose_array_and_odometry_carry_the_hand_written_pose():
    R_paper, R_ros, q, (nose, left, up) = _hand()
    p_paper = np.array([[1.0, 2.0, 3.0]])
    msg = messages.pose_array(0.5, p_paper, R_paper[None], "world")
    pose = msg.poses[0]
    assert (pose.position.x, pose.position.y, pose.position.z) == pytest.approx((2.0, -1.0, 3.0))
    o = pose.orientation
    assert [o.x, o.y, o.z, o.w] == pytest.approx(list(q), abs=1e-15)
    # the body flying along its nose at 3 m/s, rolling at 0.2 rad/s (about the paper's B_y, forward)
    v_G = 3.0 * R_paper[:, 1]
    w_B = np.array([0.0, 0.2, 0.0])
    od = messages.odometry(0.5, p_paper[0], R_paper, v_G, w_B, "world", "body")
    o = od.pose.pose.orientation
    assert [o.x, o.y, o.z, o.w] == pytest.approx(list(q), abs=1e-15)
    lin, ang = od.twist.twist.linear, od.twist.twist.angular  # child (body) frame, REP-103: x forward
    assert (lin.x, lin.y, lin.z) == pytest.approx((3.0, 0.0, 0.0), abs=1e-14)
    assert (ang.x, ang.y, ang.z) == pytest.approx((0.2, 0.0, 0.0), abs=1e-15)


def test_the_view_reads_the_hand_written_section_axes():
    R_paper, _, q, (nose, left, up) = _hand()
    wx, wy, wz = beam_run.section_axes(q[None])
    np.testing.assert_allclose(wx[0], -left, atol=1e-15)  # the reference line: the right wing
    np.testing.assert_allclose(wy[0], nose, atol=1e-15)  # toward the leading edge
    np.testing.assert_allclose(wz[0], up, atol=1e-15)
    np.testing.assert_allclose(beam_run.quat_matrix(q), frames.rotation_to_ros(R_paper), atol=1e-15)
