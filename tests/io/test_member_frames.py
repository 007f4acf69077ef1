"""tf_static's member frames of a tree: a member hung from another sits where the joint puts it on the
undeformed parent (the elbow frame: leg2 at leg1's tip, turned 90 degrees), members hung from the body where
their root puts them."""
from pathlib import Path

import numpy as np

from strainbeam_ros.config import load_case
from strainbeam_ros.core import solvers
from strainbeam_ros.ros import frames, outputs


def test_elbow_member_frames_put_leg2_at_the_elbow_turned_90_degrees():
    c = load_case(Path(__file__).resolve().parents[2] / "config" / "cases" / "elbow_frame.yaml")
    system, _, _ = solvers.build_system(c)
    names, rows = outputs.Outputs(c, system).member_frames
    assert names == ["leg1", "leg2"]
    np.testing.assert_allclose(rows[0], [0, 0, 0, 0, 0, 0, 1], atol=1e-14)
    np.testing.assert_allclose(rows[1, 0:3], frames.vector_to_ros(np.array([10.0, 0.0, 0.0])), atol=1e-12)
    # +90 degrees about B_z (paper) is +90 degrees about the ROS z (up in both)
    np.testing.assert_allclose(np.abs(rows[1, 3:7]), [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    assert rows[1, 5] * rows[1, 6] > 0
