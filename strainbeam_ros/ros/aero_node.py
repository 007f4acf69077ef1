"""Aero node: owns the Peters inflow states and answers the solver's strip motions with loads.

A thin adapter over core.aero.partitioned.InflowServer (the coupling scheme is documented
there and in docs/ros_service.md).  Topics (relative names):
  aero/motion  strainbeam_msgs/StripMotion  (subscribed) the solver's requests (LINEARIZE, COMMIT, ...)
  aero/loads   strainbeam_msgs/StripLoads   the answers (loads, derivatives), same sequence number
  aero/state   strainbeam_msgs/AeroState    inflow, angle of attack, lift, moment, drag per strip,
                                            one per lifting member at every committed step
A request the server cannot answer (a step with no state to advance from) is answered with
ok = false and the reason; the solver stops with that error.
Parameters (PARAMETERS, with their defaults): the same `case` and `overrides` as the solver node.
"""
from __future__ import annotations

import gc
from dataclasses import replace

import rclpy
import rclpy.executors
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from strainbeam_msgs.msg import AeroState, StripLoads, StripMotion

from ..config import ConfigError, load_case, resolve_case_path
from ..core import structure as stc
from ..core.aero import partitioned as pt
from ..core.aero.strips import AeroModel
from ..core.integrators import generalized_alpha as ga
from . import frames, messages, outputs, stopping

PARAMETERS = {
    "case": "hale_wing_aero",
    "overrides": [""],
    "frame_prefix": "",
}

# the protocol is lock-step: nothing may be dropped, and a reply is matched by sequence
COUPLING_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
STATE_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


class AeroNode(Node):
    def __init__(self, **overrides):
        super().__init__("strainbeam_aero")
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, overrides.get(name, default))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.case = load_case(resolve_case_path(p["case"]), [o for o in p["overrides"] if o])
        if self.case.aero is None:
            raise ConfigError(f"{p['case']}: aero: the case has no aero section (nothing for an aero node to do)")
        asm = stc.assemble(self.case)
        self.model = AeroModel(asm, self.case.aero)
        self.server = pt.InflowServer(self.model, ga.AlphaParams.of(self.case.transient))
        self.members = [asm.structure.members[m].name for m in self.case.aero.members]
        self.body = p["frame_prefix"] + frames.BODY_FRAME
        # no QoS event handlers: every answer goes through one executor wait, and each handler is one more
        # entity in it (ros/solver_node.py measured the cost)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pub_loads = self.create_publisher(StripLoads, "aero/loads", COUPLING_QOS, event_callbacks=quiet)
        # transient-local: the solver sees a recorder's subscription before this node has matched it
        # (discovery is pairwise), so the last 100 states (1 s at 10 ms steps) are kept for transient-local
        # subscribers that match late (the recorder adopts the offered durability)
        self.pub_state = self.create_publisher(AeroState, "aero/state", STATE_QOS, event_callbacks=quiet)
        # raw subscription, parsed from the bytes (ros/messages.py): no message objects on the coupling
        self.create_subscription(StripMotion, "aero/motion", self._on_raw_motion, COUPLING_QOS, raw=True,
                                 event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
        self.wind = None  # (start time ns, wind in G): this node owns the aerodynamics, so it applies it
        if self.case.aero.wind_input:
            from geometry_msgs.msg import Vector3Stamped

            self.create_subscription(Vector3Stamped, "wind/command", self._on_wind, 10)
        self.answered = 0
        self._published_step = None

    def _on_wind(self, msg):
        try:
            self.wind = messages.wind_from_msg(msg)
        except messages.CommandError as e:
            self.get_logger().warn(f"rejected wind: {e}", throttle_duration_sec=1.0)

    def _on_raw_motion(self, data: bytes):
        sequence, req = messages.load_request(data)
        self._on_motion(sequence, req)

    def _on_motion(self, sequence: int, req):
        if self.wind is not None and req.motion is not None and self.wind[0] <= int(round(req.t * 1e9)):
            req = replace(req, wind=self.wind[1])
        try:
            loads = self.server(req)
        except pt.CouplingError as e:
            self.get_logger().error(f"cannot answer step {req.step}: {e}")
            if req.kind != pt.COMMIT or req.predict:
                self.pub_loads.publish(messages.strip_loads(req.t, sequence, req.step, None, str(e), self.body))
            return
        if loads is not None:  # a COMMIT is answered only with a predicted linearization
            self.pub_loads.publish(messages.strip_loads(req.t, sequence, req.step, loads, "", self.body))
            self.answered += 1
        if req.kind == pt.COMMIT:
            # the committed state's evaluation (at the accepted motion, or the last trial answered)
            self._publish_state(self.server.committed, self.server.last_evaluation)

    def _publish_state(self, st, aev):
        if st is None or aev is None or st.step == self._published_step:
            return
        self._published_step = st.step
        for data in outputs.aero_states_cdr(self.case, self.model, st.t, st.lam, aev):
            self.pub_state.publish(data)


def main(args=None):
    # a signal ends the node between two instructions with the context still valid (ros/stopping.py)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stopping.install()
    try:
        node = AeroNode()
    except stopping.StopRequested as e:
        stopping.ignore()
        rclpy.shutdown()
        return e.code
    except ConfigError as e:
        print(f"strainbeam aero_node: error: {e}", flush=True)
        rclpy.shutdown()
        return 2
    try:
        gc.collect()
        gc.freeze()  # the model and the node live as long as the process: out of the collector's way
        stopping.spin(node)
        return 0
    except stopping.StopRequested as e:
        return e.code
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        return 0
    finally:
        stopping.ignore()
        stopping.flush(node, 2.0)  # the last aero states reach a lagging recorder before the writer goes
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    import sys

    sys.exit(main())
