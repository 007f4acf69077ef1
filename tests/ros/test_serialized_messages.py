"""The solver's per-step outputs serialized straight from arrays (ros/messages.py Cdr) decode, with
rclpy's own deserializer, to exactly the typed messages the reference builders make; so do the aero
node's states, and the coupling protocol's jacobian survives the REP-103 conversion exactly."""
import numpy as np
import pytest

from ros_required import require_ros  # noqa: E402

require_ros()
from rclpy.serialization import deserialize_message  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402
from strainbeam_ros.core.aero import partitioned as pt  # noqa: E402
from strainbeam_ros.core.integrators import generalized_alpha as ga  # noqa: E402
from strainbeam_ros.ros import messages, outputs  # noqa: E402


def _equal(a, b):
    """Field-by-field equality of two ROS messages (arrays compared as arrays, NaN equal to NaN)."""
    assert type(a) is type(b)
    for name in a.get_fields_and_field_types():
        x, y = getattr(a, name), getattr(b, name)
        if hasattr(x, "get_fields_and_field_types"):
            _equal(x, y)
        elif isinstance(x, (list, tuple)) and x and hasattr(x[0], "get_fields_and_field_types"):
            assert len(x) == len(y), name
            for u, v in zip(x, y):
                _equal(u, v)
        elif isinstance(x, float):
            assert x == y or (np.isnan(x) and np.isnan(y)), name
        else:
            xa, ya = np.asarray(x), np.asarray(y)
            if xa.dtype.kind == "f":
                assert xa.shape == ya.shape and np.array_equal(xa, ya, equal_nan=True), name
            else:
                assert list(x) == list(y) if isinstance(x, (list, tuple)) or xa.ndim else x == y, name


def _step(case_name, modes=None, steps=3, **overrides):
    case = load_case(resolve_case_path(case_name), [f"{k}={v}" for k, v in overrides.items()])
    system, _, _ = solvers.build_system(case, modes=modes)
    s = solvers.initial(system, case)
    p = ga.AlphaParams.of(case.transient)
    info = None
    for _ in range(steps):
        s, info = ga.step(system, s, case.transient.dt, p)
    return case, system, s, info


@pytest.mark.parametrize("name, modes", [("hale_wing_aero", None), ("free_beam_6m", 3), ("cantilever_1m", None)])
def test_serialized_outputs_decode_to_the_typed_messages(name, modes):
    case, system, s, info = _step(name, modes)
    out = outputs.Outputs(case, system, "sb/", system.aero)
    out.update_gauges(s.t, info.evaluation)
    typed = out.messages(s, info.evaluation, info.iterations, info.residual)
    raw = out.serialized(s, info.evaluation, info.iterations, info.residual)
    assert [t for t, _ in typed] == [t for t, _ in raw]
    types = outputs.topic_types(case, system.aero is not None)
    for (topic, msg), (_, data) in zip(typed, raw):
        ty = types.get(topic) or outputs.GAUGE_TYPE
        _equal(deserialize_message(data, messages.message_class(ty)), msg)
    if case.gauges:
        assert "strain_gauges" in dict(raw)


def test_invalid_gauges_and_empty_frames_serialize_too():
    data, each = messages.strain_gauges_cdr(1.5, ["a", "bc"], [np.nan, 2e-4], [1e-4, 2e-4], [False, True], "")
    arr, typed_each = messages.strain_gauges(1.5, ["a", "bc"], [np.nan, 2e-4], [1e-4, 2e-4], [False, True], "")
    from strainbeam_msgs.msg import StrainGauge, StrainGaugeArray

    _equal(deserialize_message(data, StrainGaugeArray), arr)
    for b, m in zip(each, typed_each):
        _equal(deserialize_message(b, StrainGauge), m)
    from rosgraph_msgs.msg import Clock

    _equal(deserialize_message(messages.clock_cdr(12.345678901), Clock), messages.clock(12.345678901))


def test_strip_loads_with_jacobian_round_trip_exactly():
    rng = np.random.default_rng(3)
    n = 5
    J = rng.standard_normal((n, pt.LOAD_WIDTH, pt.MOTION_WIDTH))
    point = rng.standard_normal((n, pt.MOTION_WIDTH))
    loads = pt.StripLoads(rng.standard_normal((n, 3)), rng.standard_normal((n, 3)), J, point, 7, 0.07, 1.5e-11)
    from strainbeam_msgs.msg import StripLoads

    data = messages.strip_loads(0.06, 42, 6, loads, "", "body")
    msg = deserialize_message(data, StripLoads)  # the CDR layout is the message's
    seq, error, back = messages.loads_from_msg(data)
    assert seq == 42 and error is None
    assert msg.sequence == 42 and msg.step == 7 and msg.time == 0.07 and msg.ok and msg.header.frame_id == "body"
    for f in ("force", "moment", "jacobian", "point"):
        assert np.array_equal(getattr(back, f), getattr(loads, f)), f
    assert back.step == 7 and back.t == 0.07 and back.linearization_error == 1.5e-11
    assert np.array_equal(np.frombuffer(msg.force, dtype=float), messages.frames.vector_to_ros(loads.force).reshape(-1))
    # the jacobian in the message maps the message's (REP-103) motion to its loads
    dm = rng.standard_normal((n, pt.MOTION_WIDTH))
    lin_paper = np.einsum("kij,kj->ki", J, dm)
    Jr = np.frombuffer(msg.jacobian, dtype=float).reshape(n, 6, 24)
    lin_ros = np.einsum("kij,kj->ki", Jr, messages.motion_rows_to_ros(dm))
    assert np.allclose(lin_ros[:, :3], messages.frames.vector_to_ros(lin_paper[:, :3]), rtol=0, atol=1e-12)
    assert np.allclose(lin_ros[:, 3:], messages.frames.vector_to_ros(lin_paper[:, 3:]), rtol=0, atol=1e-12)
    # plain loads and an error answer
    plain = pt.StripLoads(rng.standard_normal((n, 3)), rng.standard_normal((n, 3)), linearization_error=2e-9)
    seq, error, back = messages.loads_from_msg(messages.strip_loads(0.5, 43, 50, plain, "", "body"))
    assert seq == 43 and back.jacobian is None and np.array_equal(back.moment, plain.moment)
    data = messages.strip_loads(0.5, 44, 50, None, "no inflow state at step 49", "body")
    msg = deserialize_message(data, StripLoads)
    assert not msg.ok and msg.error == "no inflow state at step 49" and len(msg.force) == 0
    assert messages.loads_from_msg(data) == (44, "no inflow state at step 49", None)


def test_a_commit_with_motion_round_trips():
    case, system, s, info = _step("hale_wing_aero", steps=1)
    ev = info.evaluation
    motion = system.aero.strip_motion(ev.kin, ev.beta, ev.h_acc0)
    req = pt.LoadRequest(pt.COMMIT, 4, 0.04, 0.01, motion, ev.C_BG, {"flap": (0.1, 0.0)}, predict=True)
    from strainbeam_msgs.msg import StripMotion

    data = messages.strip_motion(req, 9, "body")
    msg = deserialize_message(data, StripMotion)  # the CDR layout is the message's
    assert (msg.kind, msg.predict, msg.sequence, msg.step, msg.dt) == (pt.COMMIT, True, 9, 4, 0.01)
    assert list(msg.surface_names) == ["flap"] and list(msg.deflections) == [0.1]
    assert np.array_equal(np.frombuffer(msg.rotation, dtype=float),
                          messages.frames.rotation_to_ros(motion.R).reshape(-1))
    seq, back = messages.load_request(data)
    assert seq == 9 and back.kind == pt.COMMIT and back.predict and back.step == 4 and back.dt == 0.01
    assert np.array_equal(pt.pack_motion(back.motion), pt.pack_motion(motion))
    assert np.array_equal(back.C_BG, ev.C_BG)
    assert back.deflections == {"flap": (0.1, 0.0)}
    data = messages.strip_motion(pt.LoadRequest(pt.COMMIT, 4, 0.04, 0.0, None, np.eye(3)), 10, "body")
    assert len(deserialize_message(data, StripMotion).rotation) == 0
    seq, bare = messages.load_request(data)
    assert seq == 10 and bare.motion is None and not bare.predict
