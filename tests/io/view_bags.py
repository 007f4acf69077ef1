"""Bags for the view and plot tests.

real_bag: a short run of a case through the project's offline recorder (ros/offline.BagSink: the
topics and bytes the nodes publish), plus flap commands and one external load written next to
them (they are only recorded, not fed back into the run: the view only reads them).
synthetic_bag: a straight beam whose tip moves as a known sine, for checks with exact answers.
"""
from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Twist, Vector3
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from strainbeam_msgs.msg import BeamState, ExternalLoad, ExternalLoadArray

from strainbeam_ros.config import load_case, resolve_case_path
from strainbeam_ros.core import solvers
from strainbeam_ros.io.bag import BagWriter
from strainbeam_ros.ros import offline

FLAP_HZ = 2.0
LOAD = (0.0, 0.0, 40.0)  # N, dead, at the tip from LOAD_STEP on
LOAD_STEP = 5


def stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def real_bag(path, case_name: str = "hale_wing_flap", duration: float = 0.3, overrides=(), flap: float = 0.1):
    """Record `duration` s of the case into bag folder `path`; returns the case."""
    case = load_case(resolve_case_path(case_name), list(overrides))
    system, aero, server = offline.build(case, "node")
    with offline.BagSink(case, system, aero, server, path) as sink:
        bag = sink.bag
        bag.add_topic("control_surfaces/command", "sensor_msgs/msg/JointState")
        bag.add_topic("loads/external", "strainbeam_msgs/msg/ExternalLoadArray")
        member = case.structure.members[0].name

        def on_step(s, info):
            sink.on_step(s, info)
            ns = int(round(s.t * 1e9))
            if flap and case.aero is not None and case.aero.control_surfaces:
                cmd = JointState(header=Header(stamp=stamp(ns)), name=[case.aero.control_surfaces[0].name],
                                 position=[flap * math.sin(2 * math.pi * FLAP_HZ * s.t)])
                bag.write("control_surfaces/command", ns, serialize_message(cmd))
            if s.index == LOAD_STEP:
                ld = ExternalLoadArray(header=Header(stamp=stamp(ns), frame_id="world"), loads=[
                    ExternalLoad(station=f"{member}/tip", force=Vector3(x=LOAD[0], y=LOAD[1], z=LOAD[2]))])
                bag.write("loads/external", ns, serialize_message(ld))

        r = solvers.simulate(case, system, duration, record_nodes=False, on_step=on_step)
        assert r.error is None, r.error
    return case


def synthetic_bag(path, freq: float = 1.7, amp: float = 0.05, dt: float = 0.01, n: int = 2000, nodes: int = 5,
                  length: float = 1.0, custom_data=None, with_clock: bool = True, chunk_size: int = 1 << 20):
    """A straight beam along -y (REP-103: a wing along B_x) of `nodes` nodes whose node i moves up by
    amp (s_i / length)^2 sin(2 pi freq t); node velocities are the exact derivative.  Returns t."""
    t = np.arange(n) * dt
    s = np.linspace(0.0, length, nodes)
    shape = (s / length) ** 2
    q = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)  # node frames aligned with the body frame
    with BagWriter(path, custom_data=custom_data, chunk_size=chunk_size) as bag:
        bag.add_topic("beam/state", "strainbeam_msgs/msg/BeamState")
        if with_clock:
            bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for k, tk in enumerate(t):
            ns = int(round(tk * 1e9))
            z = amp * shape * math.sin(2 * math.pi * freq * tk)
            vz = amp * shape * 2 * math.pi * freq * math.cos(2 * math.pi * freq * tk)
            kappa = 2 * amp / length ** 2 * math.sin(2 * math.pi * freq * tk)
            msg = BeamState(header=Header(stamp=stamp(ns), frame_id="world"), step=k,
                            strain=[0.0, 0.0, -kappa, 0.0] * ((nodes - 1) // 2),
                            strain_rate=[0.0] * (4 * ((nodes - 1) // 2)),
                            node_poses=[Pose(position=Point(x=0.0, y=-float(si), z=float(zi)), orientation=q)
                                        for si, zi in zip(s, z)],
                            node_velocities=[Twist(linear=Vector3(x=0.0, y=0.0, z=float(v))) for v in vz],
                            member_names=["beam"], member_node_counts=[nodes])
            bag.write("beam/state", ns, serialize_message(msg))
            if with_clock:
                bag.write("/clock", ns, serialize_message(Clock(clock=stamp(ns))))
    return t
