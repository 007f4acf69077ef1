"""Frame and message conversion, without a ROS graph."""
import numpy as np
import pytest

from strainbeam_ros.ros import frames

from ros_required import require_ros  # noqa: E402

messages = require_ros("strainbeam_ros.ros.messages")


def test_paper_axes_map_to_rep103():
    # B_y (forward) -> x, B_x (right wing) -> -y (y is left), B_z -> z
    np.testing.assert_allclose(frames.vector_to_ros([0, 1, 0]), [1, 0, 0])
    np.testing.assert_allclose(frames.vector_to_ros([1, 0, 0]), [0, -1, 0])
    np.testing.assert_allclose(frames.vector_to_ros([0, 0, 1]), [0, 0, 1])
    assert np.linalg.det(frames.R_ROS_PAPER) == pytest.approx(1.0)


def test_quaternion_round_trip_against_rotation_matrix():
    rng = np.random.default_rng(0)
    for _ in range(50):
        A = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        if np.linalg.det(A) < 0:
            A[:, 0] *= -1
        x, y, z, w = frames.quaternion_xyzw(A)
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(R, A, atol=1e-12)


def test_sim_time_is_exact_integer_nanoseconds():
    assert frames.sim_time(0.001 * 3) == (0, 3_000_000)
    assert frames.sim_time(12.5) == (12, 500_000_000)


def test_pose_array_of_undeformed_beam_is_identity_oriented_along_minus_y():
    p = np.array([[0, 0, 0], [0.5, 0, 0], [1.0, 0, 0]], float)
    R = np.tile(np.eye(3), (3, 1, 1))
    msg = messages.pose_array(0.25, p, R, "world")
    assert msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 250_000_000
    assert msg.header.frame_id == "world"
    assert msg.poses[2].position.y == pytest.approx(-1.0)  # the right wing points to -y (REP-103: y left)
    q = msg.poses[1].orientation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((0, 0, 0, 1))


def test_joint_state_commands_are_validated():
    from sensor_msgs.msg import JointState

    surfaces = {"aileron": (-0.2, 0.2)}
    ok = messages.deflections_from_joint_state(JointState(name=["aileron"], position=[0.1], velocity=[0.5]), surfaces)
    assert ok == {"aileron": (0.1, 0.5)}
    for bad in (JointState(name=["rudder"], position=[0.1]), JointState(name=["aileron"], position=[float("nan")]),
                JointState(name=["aileron"], position=[0.1, 0.2]), JointState(name=["aileron"], position=[0.3]),
                JointState(name=["aileron"], position=[-0.3]), JointState(name=["aileron"], position=[-0.2000001]),
                JointState(name=["aileron"], position=[0.2000001])):
        with pytest.raises(messages.CommandError):
            messages.deflections_from_joint_state(bad, surfaces)
    # both limits themselves are accepted
    for edge in (-0.2, 0.2):
        assert messages.deflections_from_joint_state(JointState(name=["aileron"], position=[edge]), surfaces) == {
            "aileron": (edge, 0.0)}
    asym = {"flap": (-0.1, 0.3)}  # an asymmetric range: each limit is its own
    assert messages.deflections_from_joint_state(JointState(name=["flap"], position=[0.25]), asym) == {"flap": (0.25, 0.0)}
    for bad in (-0.15, 0.35):
        with pytest.raises(messages.CommandError):
            messages.deflections_from_joint_state(JointState(name=["flap"], position=[bad]), asym)


def test_body_state_from_odometry_inverts_odometry_and_rep103_pitch_is_nose_down():
    from strainbeam_ros.control import attitude_hold as ah
    from strainbeam_ros.core import trim as tr
    from strainbeam_ros.core.rigid_body import quat_to_matrix

    theta, q = 0.1, 0.2  # nose up, pitching up (about B_x, the right wing)
    zeta, v_B = tr.level_flight(theta, 25.0)
    C = quat_to_matrix(zeta)
    P, w = np.array([1.0, 2.0, 3.0]), np.array([q, 0.03, -0.04])
    msg = messages.odometry(1.25, P, C, C @ v_B, w, "world", "body")
    o = msg.pose.pose.orientation
    # REP-103: pitch about y (left) positive is nose down, so the paper's nose-up theta reads negative
    assert np.arcsin(2 * (o.w * o.y - o.z * o.x)) == pytest.approx(-theta, abs=1e-12)
    assert msg.twist.twist.angular.y == pytest.approx(-q, abs=1e-15)
    t, P1, C1, v1, w1 = messages.body_state_from_odometry(msg)
    assert t == 1.25
    np.testing.assert_allclose(P1, P, atol=1e-15)
    np.testing.assert_allclose(C1, C, atol=1e-15)
    np.testing.assert_allclose(v1, v_B, atol=1e-13)
    np.testing.assert_allclose(w1, w, atol=1e-15)
    assert ah.pitch(C1) == pytest.approx(theta, abs=1e-15)
