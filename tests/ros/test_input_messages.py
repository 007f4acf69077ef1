"""Message -> core input conversion for loads/external and wind/command, without a graph."""
import math

import numpy as np
import pytest

from ros_required import require_ros  # noqa: E402

require_ros()
from geometry_msgs.msg import Vector3, Vector3Stamped  # noqa: E402
from strainbeam_msgs.msg import ExternalLoad, ExternalLoadArray  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.ros import messages  # noqa: E402
from strainbeam_ros.ros.solver_node import _stations  # noqa: E402

STATIONS = _stations(load_case(resolve_case_path("cantilever_1m")))


def _one(**kw):
    return messages.applied_loads_from_msg(ExternalLoadArray(loads=[ExternalLoad(**kw)]), STATIONS)


def test_stations_arc_length_frames_and_follower():
    (tip,) = _one(station="tip", force=Vector3(x=1.0, y=2.0, z=3.0))
    # world (REP-103: x forward, y left) -> paper G (x right wing, y forward)
    assert tip.member == 0 and tip.s == 1.0 and tip.force == (-2.0, 1.0, 3.0) and not tip.follower
    (case_point,) = _one(station="tip_force", moment=Vector3(z=1.0))
    assert case_point.s == 1.0 and case_point.moment == (0.0, 0.0, 1.0)
    (mid,) = _one(member="beam", s=0.37, force=Vector3(x=1.0), follower=True)
    # follower loads are given along the local (w_x, w_y, w_z) axes: no conversion
    assert mid.s == 0.37 and mid.force == (1.0, 0.0, 0.0) and mid.follower
    (unnamed,) = _one(s=0.5, force=Vector3(z=1.0))  # one member: it may be left out
    assert unnamed.member == 0


@pytest.mark.parametrize("kw, text", [
    (dict(station="wingtip"), "unknown station 'wingtip'"),
    (dict(member="tail", s=0.1), "unknown member 'tail'"),
    (dict(s=1.5), "off the member"),
    (dict(s=-0.1), "off the member"),
    (dict(station="tip", force=Vector3(z=math.nan)), "non-finite"),
    (dict(station="tip", moment=Vector3(x=math.inf)), "non-finite"),
])
def test_bad_loads_are_rejected_with_the_reason(kw, text):
    with pytest.raises(messages.CommandError, match=text):
        _one(**kw)


def test_wind_message():
    m = Vector3Stamped(vector=Vector3(x=1.0, y=0.0, z=0.5))
    m.header.frame_id = "world"
    m.header.stamp.sec = 2
    start, w = messages.wind_from_msg(m)
    assert start == 2_000_000_000 and np.allclose(w, [0.0, 1.0, 0.5])  # ROS x forward = paper G y
    m.header.frame_id = "body"
    with pytest.raises(messages.CommandError, match="world frame"):
        messages.wind_from_msg(m)
    m.header.frame_id = ""
    m.vector.z = math.nan
    with pytest.raises(messages.CommandError, match="non-finite"):
        messages.wind_from_msg(m)
