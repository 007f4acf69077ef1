"""Example controller in the loop: pitch-attitude hold of a free-flying aircraft on its elevator.

Subscribes `body/odom`, runs the pure law of control/attitude_hold.py on every reading (pitch and
pitch rate about the trim of the case) and publishes the elevator command on
`control_surfaces/command` (sensor_msgs/JointState, the control `surface`), stamped with the reading's
sim time: what a solver in lock-step (`lockstep_trigger:=command`) waits for.  The trim (theta*,
delta_e*) is the case's at its aero.speed (core.trim, the same case and overrides as the solver's);
k_theta and k_q default to the gains designed on the linearization about it (attitude_hold.design,
seconds to a minute at start-up; give both to skip it).  `enabled:=false` publishes the trim's
elevator at the same instants: the open-loop reference of the same harness.

    python -m strainbeam_ros.ros.attitude_hold_node --ros-args -p case:=hale_aircraft -p surface:=elevator
"""
from __future__ import annotations

import math

from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ..control import attitude_hold as ah
from . import messages, stopping

PARAMETERS = {
    "case": "hale_aircraft",
    "overrides": [""],  # dotted `--set` strings, as the solver node's
    "surface": "elevator",  # the control (aero.controls) or surface the command names
    "k_theta": math.nan,  # rad/rad; NaN: designed (attitude_hold.design)
    "k_q": math.nan,  # rad/(rad/s)
    "limit": ah.PitchGains.limit,
    "enabled": True,
}

QUEUE_DEPTH = 1000


class AttitudeHoldNode(Node):
    def __init__(self):
        super().__init__("strainbeam_attitude_hold")
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, default)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.p = p
        self.trim, self.gains = setup(p["case"], [o for o in p["overrides"] if o], float(p["k_theta"]),
                                      float(p["k_q"]), float(p["limit"]), bool(p["enabled"]))
        self.get_logger().info(f"trim: pitch {self.trim.pitch:.6g} rad, elevator {self.trim.elevator:.6g} rad; "
                               f"gains k_theta {self.gains.k_theta:g}, k_q {self.gains.k_q:g}, "
                               f"limit {self.gains.limit:g} rad; enabled {p['enabled']}")
        # the subscription before the publisher: a lock-step solver starts once it sees both (a command
        # publisher and a subscriber on body/odom), and the initial state must reach this node
        self.create_subscription(Odometry, "body/odom", self._on_odom, QUEUE_DEPTH)
        self.pub = self.create_publisher(JointState, "control_surfaces/command", QUEUE_DEPTH)
        self.commands = 0

    def _on_odom(self, msg: Odometry):
        _, _, C_GB, _, omega = messages.body_state_from_odometry(msg)
        delta = self.trim.elevator
        if self.p["enabled"]:
            delta = ah.command(self.gains, self.trim, ah.pitch(C_GB), float(omega[0]))
        out = JointState(name=[self.p["surface"]], position=[float(delta)], velocity=[])
        out.header.stamp = msg.header.stamp
        self.pub.publish(out)
        self.commands += 1


def setup(case_name: str, overrides, k_theta: float, k_q: float, limit: float, design: bool = True):
    """(attitude_hold.Trim, PitchGains) of the case: its trim at aero.speed and the given gains, or where
    either is NaN (and `design`) the designed ones."""
    from ..config import load_case, resolve_case_path
    from ..core import trim as tr

    case = load_case(resolve_case_path(case_name), list(overrides))
    res = tr.trim(case)
    gains = ah.PitchGains(k_theta, k_q, limit)
    if math.isnan(k_theta) or math.isnan(k_q):
        gains = ah.gains_for(case, res, limit).gains if design else ah.PitchGains(0.0, 0.0, limit)
    return ah.Trim(res.pitch, res.elevator), gains


def main(args=None):
    return stopping.run(AttitudeHoldNode, args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
