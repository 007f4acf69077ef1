"""tf, tf_static and joint_states: the frames and actuators a ROS viewer or controller looks for."""
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from ros_required import require_ros  # noqa: E402

require_ros()

from rclpy.qos import DurabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402
from strainbeam_ros.core.integrators import generalized_alpha as ga  # noqa: E402
from strainbeam_ros.ros import messages, outputs  # noqa: E402

UPSTREAM_TF_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"  # Jazzy tf2_msgs


def _run(name, steps=2, inputs=None, overrides=()):
    case = load_case(resolve_case_path(name), list(overrides))
    system, _, _ = solvers.build_system(case)
    s = solvers.initial(system, case)
    p = ga.AlphaParams.of(case.transient)
    info = None
    for _ in range(steps):
        s, info = ga.step(system, s, case.transient.dt, p, inputs)
    return case, system, s, info


def _decoded(raw, topic):
    ty = messages.message_class(outputs.TOPIC_TYPES[topic])
    return [deserialize_message(d, ty) for t, d in raw if t == topic]


def _matrix(tr):
    q = tr.transform.rotation
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    T[:3, 3] = [tr.transform.translation.x, tr.transform.translation.y, tr.transform.translation.z]
    return T


def test_tf_chain_world_body_member_places_the_clamped_root_node():
    """world -> body (tf) composed with body -> wing (tf_static) is the pose beam/poses gives the wing's
    root node, which is clamped to the member's root frame (2 deg pitch on the HALE wing)."""
    case, system, s, info = _run("hale_wing_aero")
    out = outputs.Outputs(case, system, "sb/", None)
    raw = out.serialized(s, info.evaluation, info.iterations, info.residual)
    (tf,), (static,) = _decoded(raw, "tf"), _decoded(raw, "tf_static")
    assert [(x.header.frame_id, x.child_frame_id) for x in tf.transforms] == [("sb/world", "sb/body")]
    wing = case.structure.members[0]
    assert [(x.header.frame_id, x.child_frame_id) for x in static.transforms] == [("sb/body", wing.name)]
    poses = _decoded(raw, "beam/poses")[0].poses
    root = poses[system.asm.node_offsets[0]]
    T_root = np.eye(4)
    T_root[:3, :3] = Rotation.from_quat([root.orientation.x, root.orientation.y, root.orientation.z,
                                         root.orientation.w]).as_matrix()
    T_root[:3, 3] = [root.position.x, root.position.y, root.position.z]
    T = _matrix(tf.transforms[0]) @ _matrix(static.transforms[0])
    assert np.allclose(T, T_root, rtol=0, atol=1e-12)
    # the 2 deg root pitch raises the leading edge: REP-103 forward is x, so the member's frame is
    # rotated about the body's -y (right wing span) axis by 2 deg
    assert np.degrees(Rotation.from_matrix(_matrix(static.transforms[0])[:3, :3]).magnitude()) == pytest.approx(2.0)


def test_tf_static_goes_out_once_per_run_and_again_after_a_reset():
    case, system, s, info = _run("cantilever_1m")
    out = outputs.Outputs(case, system, "", None)
    counts = []
    for _ in range(3):
        counts.append(sum(t == "tf_static" for t, _ in out.serialized(s, info.evaluation, 1, 0.0)))
    out.reset(0.0)
    counts.append(sum(t == "tf_static" for t, _ in out.serialized(s, info.evaluation, 1, 0.0)))
    assert counts == [1, 0, 0, 1]
    assert all(sum(t == "tf" for t, _ in out.serialized(s, info.evaluation, 1, 0.0)) == 1 for _ in range(2))
    q = outputs.publisher_qos("tf_static")
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL and q.depth == 1
    q = outputs.publisher_qos("tf")
    assert q.durability == DurabilityPolicy.VOLATILE and q.depth == outputs.OUTPUT_DEPTH >= 1000


def test_joint_states_carry_the_deflections_the_aerodynamics_applies():
    """Commanded surfaces report their command (deflection, rate); the others the case's deflection."""
    case, system, s, info = _run("hale_wing_flap")
    names = [c.name for c in case.aero.control_surfaces]
    assert "joint_states" in outputs.topic_types(case, True)
    out = outputs.Outputs(case, system, "", None)
    cmd = {names[0]: (0.1, -0.4)}
    (js,) = _decoded(out.serialized(s, info.evaluation, 1, 0.0, cmd), "joint_states")
    assert list(js.name) == names
    assert js.position[0] == 0.1 and js.velocity[0] == -0.4
    for i, c in enumerate(case.aero.control_surfaces[1:], start=1):
        assert js.position[i] == min(max(c.deflection, c.min_deflection), c.max_deflection) and js.velocity[i] == 0.0
    assert js.header.stamp.sec * 10**9 + js.header.stamp.nanosec == round(s.t * 1e9)
    assert "joint_states" not in outputs.topic_types(load_case(resolve_case_path("cantilever_1m")), False)


def test_the_tf_message_is_upstreams():
    """The TFMessage built from msg_defs/tf2_msgs has upstream Jazzy's type hash (same definition)."""
    desc = json.loads((Path(sys.prefix) / "share" / "tf2_msgs" / "msg" / "TFMessage.json").read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in desc["type_hashes"]}
    assert hashes["tf2_msgs/msg/TFMessage"] == UPSTREAM_TF_HASH


def test_markers_draw_the_beam_where_beam_poses_puts_it():
    """beam/markers: the reference line through beam/poses' node positions, coloured red where the bending
    strain is largest (the clamped root of the loaded wing), the surface's leading and trailing edges a
    chord apart, a sphere per gauge, the strip forces as lines; every 3rd state at dt = 10 ms (30 Hz)."""
    case, system, s, info = _run("hale_wing_aero", steps=3)
    out = outputs.Outputs(case, system, "", system.aero)
    assert out.marker_every == 3
    raw = out.serialized(s, info.evaluation, info.iterations, info.residual)
    (ma,) = _decoded(raw, "beam/markers")
    poses = _decoded(raw, "beam/poses")[0].poses
    by = {m.ns: m for m in ma.markers}
    assert set(by) == {"reference_line", "surface", "gauges", "lift"}
    line = by["reference_line"]
    assert line.header.frame_id == "world" and line.type == messages.MARKER_LINE_STRIP
    P = np.array([[p.x, p.y, p.z] for p in line.points])
    assert np.array_equal(P, np.array([[p.position.x, p.position.y, p.position.z] for p in poses]))
    red = np.array([c.r for c in line.colors])
    assert red[0] == pytest.approx(1.0) and red[-1] < 0.05  # bending peaks at the root, vanishes at the tip
    tri = np.array([[p.x, p.y, p.z] for p in by["surface"].points]).reshape(-1, 6, 3)
    assert len(tri) == 2 * case.structure.members[0].elements
    chord = np.linalg.norm(tri[:, 0] - tri[:, 1], axis=1)  # leading edge to trailing edge at a node
    assert np.allclose(chord, case.aero.chord, rtol=1e-12)
    assert len(by["gauges"].points) == len(case.gauges)
    root = np.array([by["gauges"].points[0].x, by["gauges"].points[0].y, by["gauges"].points[0].z])
    assert np.linalg.norm(root - P[0]) <= np.linalg.norm(P[1] - P[0])  # the root gauge sits at the root
    assert len(by["lift"].points) == 2 * system.aero.n_strips
    counts = []
    for k in range(6):
        s2 = dataclasses.replace(s, index=k)
        counts.append(sum(t == "beam/markers" for t, _ in out.serialized(s2, info.evaluation, 1, 0.0)))
    assert counts == [1, 0, 0, 1, 0, 0]


def test_rep105_frame_names_rename_world_and_body_everywhere():
    """frame_names rep105: tf says odom -> base_link, every stamped output is in odom, and a command given
    in odom is taken (in world it is refused, naming the known frames)."""
    from strainbeam_ros.core import structure as stc  # noqa: F401
    from strainbeam_ros.ros import frames
    from strainbeam_msgs.msg import ExternalLoad, ExternalLoadArray

    case, system, s, info = _run("cantilever_1m")
    out = outputs.Outputs(case, system, "r1/", None, "rep105")
    raw = out.serialized(s, info.evaluation, 1, 0.0)
    (tf,), (static,) = _decoded(raw, "tf"), _decoded(raw, "tf_static")
    assert (tf.transforms[0].header.frame_id, tf.transforms[0].child_frame_id) == ("r1/odom", "r1/base_link")
    assert static.transforms[0].header.frame_id == "r1/base_link"
    assert _decoded(raw, "beam/poses")[0].header.frame_id == "r1/odom"
    (odom,) = _decoded(raw, "body/odom")
    assert (odom.header.frame_id, odom.child_frame_id) == ("r1/odom", "r1/base_link")
    stations = {"tip": (0, 1.0)}
    arr = ExternalLoadArray(loads=[ExternalLoad(station="tip")])
    arr.header.frame_id = "r1/odom"
    assert messages.applied_loads_from_msg(arr, stations, None, "r1/", (), "rep105")
    arr.header.frame_id = "r1/world"
    with pytest.raises(messages.CommandError, match="r1/odom"):
        messages.applied_loads_from_msg(arr, stations, None, "r1/", (), "rep105")
    assert frames.frame_ids("", "rep105") == ("odom", "base_link")
    with pytest.raises(ValueError):
        frames.frame_ids("", "garbage")
