"""Example controller in the loop: strain-gauge feedback driving a trailing-edge flap.

Subscribes one virtual strain gauge (`strain_gauges/<gauge>`), runs the pure law of
control/strain_feedback.py on every reading and publishes the flap command on
`control_surfaces/command` (sensor_msgs/JointState), stamped with the reading's sim time:
that stamp is what a solver in lock-step (`lockstep_trigger:=command`) waits for before it
advances the control period.  `enabled:=false` publishes zero deflection at the same
instants: the open-loop reference of the same harness.

    python -m strainbeam_ros.ros.controller_node --ros-args -p gauge:=root_torsion -p surface:=flap
"""
from __future__ import annotations

import math

from rclpy.node import Node
from sensor_msgs.msg import JointState
from strainbeam_msgs.msg import StrainGauge

from ..control import strain_feedback as sf
from . import stopping

PARAMETERS = {
    "gauge": "root_torsion",
    "surface": "flap",
    "gain": sf.StrainGains.gain,
    "washout": sf.StrainGains.washout,
    "limit": sf.StrainGains.limit,
    "enabled": True,
}

QUEUE_DEPTH = 1000


class ControllerNode(Node):
    def __init__(self):
        super().__init__("strainbeam_controller")
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, default)
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.p = p
        self.gains = sf.StrainGains(float(p["gain"]), float(p["washout"]), float(p["limit"]))
        self.filter = sf.WashoutState()
        # every reading must be answered (the law's state and the lock-step solver count on it): queues
        # for 10 s of readings at 100 Hz, so a stalled process (a loaded machine) loses none of them
        self.pub = self.create_publisher(JointState, "control_surfaces/command", QUEUE_DEPTH)
        self.create_subscription(StrainGauge, f"strain_gauges/{p['gauge']}", self._on_gauge, QUEUE_DEPTH)
        self.commands = 0

    def _on_gauge(self, msg: StrainGauge):
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        delta = 0.0
        if msg.valid and math.isfinite(msg.strain):
            self.filter, delta = sf.update(self.gains, self.filter, t, msg.strain)
        if not self.p["enabled"]:
            delta = 0.0
        out = JointState(name=[self.p["surface"]], position=[float(delta)], velocity=[])
        out.header.stamp = msg.header.stamp
        self.pub.publish(out)
        self.commands += 1


def main(args=None):
    return stopping.run(ControllerNode, args)


if __name__ == "__main__":
    import sys

    sys.exit(main())
