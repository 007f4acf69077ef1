"""Solver node: advances the core's time stepper and publishes the beam at every step.

A thin adapter: the physics is `core.integrators.generalized_alpha.step` on the system that
`core.solvers.build_system` makes from the case; this file only moves data in and out.

Topics (relative names, so namespaces and remapping work; REP-103 frames, see ros/frames.py):
  beam/poses               geometry_msgs/PoseArray   node poses in `<prefix>world`
  body/odom                nav_msgs/Odometry         body frame B (free structures; fixed otherwise)
  /clock                   rosgraph_msgs/Clock       simulated time
  beam/state               strainbeam_msgs/BeamState strains, modal coordinates, node poses and velocities
  strain_gauges            strainbeam_msgs/StrainGaugeArray   all virtual gauges of the case
  strain_gauges/<name>     strainbeam_msgs/StrainGauge        one topic per gauge
  /diagnostics             diagnostic_msgs/DiagnosticArray    real-time factor, iterations, rejected commands
  control_surfaces/command sensor_msgs/JointState    (subscribed) deflections, rad (velocity optional)
Services: ~/pause, ~/resume, ~/reset, ~/step (std_srvs/Trigger: one step),
~/step_n (strainbeam_msgs/StepN), ~/set_rate (strainbeam_msgs/SetRate).
Pacing (parameter `pace`): fast (as fast as it can), realtime (wall clock x `rate`),
lockstep (advance only on ~/step or ~/step_n).
Parameters (PARAMETERS below, all declared with their defaults) come from the case file named
by `case` plus `overrides` (dotted `--set` strings), and from ROS: `--ros-args -p name:=value`
or `--ros-args --params-file solver.yaml` (node name `strainbeam_solver`).
"""
from __future__ import annotations

import gc
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import JointState
from diagnostic_msgs.msg import DiagnosticArray
from std_srvs.srv import Trigger
from strainbeam_msgs.msg import ExternalLoadArray
from strainbeam_msgs.srv import SetRate, StepN

from ..config import ConfigError, load_case, resolve_case_path
from ..core import solvers
from ..core.aero import partitioned
from ..core.integrators import generalized_alpha as ga
from . import frames, messages, outputs
from .aero_link import AeroLink
from .pacing import Pacer

# every parameter with its default, in one place
PARAMETERS = {
    "case": "cantilever_1m",
    "overrides": [""],
    "pace": "fast",
    "rate": 1.0,
    "duration": 0.0,  # s of simulated time; 0: the case's transient.duration
    "publish_every": 1,
    "modes": 0,  # 0: FEM
    "about": "",  # modes about: undeformed | deformed ('' = the case's)
    "frame_prefix": "",
    "wait_for_subscribers": 0,  # hold the first publish until this many subscribers see beam/poses
    "wait_for_all_topics": False,  # hold it until every output topic has a subscriber (a recorder)
    "aero_mode": "node",  # node: inflow owned by the aero node (partitioned); embedded: monolithic in-process
    "aero_coupling": "predicted",  # predicted | linearized | exact (core/aero/partitioned.py)
    "aero_timeout": 5.0,  # s of wall time for one aero reply
    "aero_startup_timeout": 30.0,  # s of wall time to wait for the aero node to appear
    "lockstep_trigger": "service",  # lockstep advances on ~/step(_n) (service) or on controller commands (command)
    "control_period": 1,  # steps per control period (lockstep_trigger = command)
    "command_timeout": 2.0,  # s of wall time to wait for the command stamped for the period's start
}


class SolverNode(Node):
    def __init__(self, **overrides):
        super().__init__("strainbeam_solver")
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, overrides.get(name, default))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.params = p
        ov = [o for o in p["overrides"] if o]
        self.case = load_case(resolve_case_path(p["case"]), ov)
        modes = p["modes"] or None
        self.system, _, _ = solvers.build_system(self.case, modes=modes, about=p["about"] or None)
        if p["aero_mode"] not in ("node", "embedded"):
            raise ConfigError(f"parameter aero_mode: must be node or embedded, got {p['aero_mode']!r}")
        if p["lockstep_trigger"] not in ("service", "command"):
            raise ConfigError(f"parameter lockstep_trigger: must be service or command, got {p['lockstep_trigger']!r}")
        self.embedded_aero = self.system.aero  # None without aero; the local strip geometry in node mode
        self.link = None
        if self.case.aero is not None and p["aero_mode"] == "node":
            self.link = AeroLink(self.context, self.get_namespace(), p["frame_prefix"] + frames.BODY_FRAME,
                                 p["aero_timeout"], p["aero_startup_timeout"])
            if p["aero_coupling"] not in partitioned.SCHEMES:
                raise ConfigError(f"parameter aero_coupling: must be one of {', '.join(partitioned.SCHEMES)}, "
                                  f"got {p['aero_coupling']!r}")
            self.system = partitioned.partition(self.system, self.link, p["aero_coupling"])
        tr = self.case.transient
        self.dt = tr.dt
        self.alpha = ga.AlphaParams.of(tr)
        self.duration = p["duration"] or tr.duration
        self.n_steps = int(round(self.duration / self.dt))
        self.tip = self.system.asm.tip_node(self.case.tip_member)
        self.surfaces = {}
        if self.case.aero is not None:
            self.surfaces = {c.name: (c.min_deflection, c.max_deflection) for c in self.case.aero.control_surfaces}
        self.world = p["frame_prefix"] + frames.WORLD_FRAME
        self.body = p["frame_prefix"] + frames.BODY_FRAME
        publish_aero = self.case.aero is not None and self.link is None
        self.out = outputs.Outputs(self.case, self.system, p["frame_prefix"],
                                   self.embedded_aero if publish_aero else None)
        self.pubs = {topic: self.create_publisher(messages.message_class(ty), topic, 10)
                     for topic, ty in outputs.topic_types(self.case, publish_aero).items()}
        self.pub_poses = self.pubs["beam/poses"]
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_service(StepN, "~/step_n", self._on_step_n)
        self.create_service(SetRate, "~/set_rate", self._on_set_rate)
        self.create_subscription(JointState, "control_surfaces/command", self._on_command, 10)
        self.create_subscription(ExternalLoadArray, "loads/external", self._on_loads, 10)
        self.wind = None  # (start time ns, wind in G) from wind/command
        if self.case.aero is not None and self.case.aero.wind_input:
            self.create_subscription(Vector3Stamped, "wind/command", self._on_wind, 10)
        self.stations = _stations(self.case)
        self.create_service(Trigger, "~/pause", self._srv(lambda: setattr(self, "paused", True), "paused"))
        self.create_service(Trigger, "~/resume", self._srv(lambda: setattr(self, "paused", False), "resumed"))
        self.create_service(Trigger, "~/reset", self._srv(self.reset, "reset to the initial state"))
        self.create_service(Trigger, "~/step", self._srv(lambda: setattr(self, "pending", self.pending + 1),
                                                         "step queued"))
        self.deflections: dict = {}
        self.applied: tuple = ()  # (start time ns, [structure.AppliedLoad]) of loads/external
        self.last_command_ns = -1  # stamp of the latest accepted control command
        self.command_timeouts = 0
        self.wall_step_s = 0.0  # wall time in the stepper (aero exchanges included), for /diagnostics
        self.wall_publish_s = 0.0  # wall time building and publishing messages
        self.rejected = 0
        self.rate_changed = False
        self.wall_start = time.monotonic()
        self.paused = False
        self.pending = 0
        self.failed: str | None = None
        self.started = False
        self.pacer: Pacer | None = None  # realtime pacing (run() makes it at the first step)
        self.reset()

    def _srv(self, action, text):
        def cb(request, response):
            action()
            response.success = True
            response.message = f"{text} (step {self.state.index}, t = {self.state.t:.6g} s)"
            return response
        return cb

    def _on_step_n(self, request, response):
        self.pending += int(request.steps)
        response.success = True
        response.message = f"{request.steps} steps queued"
        response.step = int(self.state.index)
        response.sim_time = messages.stamp(self.state.t)
        return response

    def _on_set_rate(self, request, response):
        if not (request.rate > 0 and np.isfinite(request.rate)):
            response.success, response.message = False, f"rate must be positive, got {request.rate}"
            return response
        self.params["rate"] = float(request.rate)
        self.rate_changed = True
        response.success, response.message = True, f"rate {request.rate:g}"
        return response

    def reset(self):
        self.state = solvers.initial(self.system, self.case)
        self.out.reset(self.state.t)
        self.iterations = 0
        self.residual = 0.0
        ev = self.system.evaluate(self.state.q, self.state.qd, self.state.u, self.state.pose, self.state.t,
                                  with_mass=False)
        self.out.update_gauges(self.state.t, ev)
        self._initial_ev = ev
        if self.started:  # at start-up, run() publishes once the subscribers it waits for are there
            self.publish_initial()

    def publish_initial(self):
        self.started = True
        self.publish(self.state, self._initial_ev)
        partitioned.commit(self.system, self.state.index, self.state.t)

    def _on_loads(self, msg):
        try:
            loads = messages.applied_loads_from_msg(msg, self.stations)
        except messages.CommandError as e:
            self.rejected += 1
            self.get_logger().warn(f"rejected external loads: {e}", throttle_duration_sec=1.0)
            self._diagnose(level=1, message=f"rejected external loads: {e}")
            return
        self.applied = (messages.stamp_ns(msg.header.stamp), loads)

    def _on_wind(self, msg):
        try:
            self.wind = messages.wind_from_msg(msg)
        except messages.CommandError as e:
            self.rejected += 1
            self.get_logger().warn(f"rejected wind: {e}", throttle_duration_sec=1.0)
            self._diagnose(level=1, message=f"rejected wind: {e}")

    def _on_command(self, msg: JointState):
        try:
            self.deflections.update(messages.deflections_from_joint_state(msg, self.surfaces))
            self.last_command_ns = messages.stamp_ns(msg.header.stamp)
        except messages.CommandError as e:
            self.rejected += 1
            self.get_logger().warn(f"rejected control command: {e}", throttle_duration_sec=1.0)
            self._diagnose(level=1, message=f"rejected control command: {e}")

    @property
    def finished(self) -> bool:
        return self.failed is not None or self.state.index >= self.n_steps

    def advance(self) -> bool:
        if self.finished:
            return False
        inputs = self._inputs(self.state.t + self.dt)
        if self.link is not None:
            inputs = partitioned.step_inputs(inputs, self.state.index + 1, self.dt)
        w0 = time.perf_counter()
        try:
            self.state, info = ga.step(self.system, self.state, self.dt, self.alpha, inputs)
        except (ga.ConvergenceError, partitioned.CouplingError) as e:
            self.failed = str(e)
            self.get_logger().error(f"solver stopped: {e}")
            self._diagnose(level=2, message=f"solver stopped: {e}")
            return False
        try:
            partitioned.commit(self.system, self.state.index, self.state.t)
        except partitioned.CouplingError as e:  # not answered: only a local inconsistency can raise
            self.get_logger().error(f"aero commit: {e}")
        w1 = time.perf_counter()
        self.wall_step_s += w1 - w0
        self.iterations, self.residual = info.iterations, info.residual
        self.out.update_gauges(self.state.t, info.evaluation)
        if self.state.index % self.params["publish_every"] == 0:
            self.publish(self.state, info.evaluation)
        self.wall_publish_s += time.perf_counter() - w1
        return True

    def _inputs(self, t_next: float) -> dict | None:
        """What the commands set for the step ending at t_next (held over the step)."""
        out = {}
        if self.deflections:
            out["deflections"] = dict(self.deflections)
        if self.applied and self.applied[0] <= int(round(t_next * 1e9)):
            out["applied_loads"] = self.applied[1]
        if self.wind is not None and self.wind[0] <= int(round(t_next * 1e9)):
            out["wind"] = self.wind[1]  # the aero node applies its own copy in node mode
        return out or None

    def publish(self, s: ga.State, ev):
        inputs = self._inputs(s.t) or {}
        for topic, data in self.out.serialized(s, ev, self.iterations, self.residual, inputs.get("deflections")):
            self.pubs[topic].publish(data)  # CDR bytes built from the arrays (ros/messages.py)
        if s.index % 10 == 0:
            self._diagnose()

    def gauge_subscribers(self) -> int:
        return sum(p.get_subscription_count() for t, p in self.pubs.items() if t.startswith("strain_gauges"))

    def advance_on_command(self):
        """Lock-step with a controller: at the start of every control period wait for the command
        stamped with the current sim time (the controller's answer to this state), at most
        command_timeout wall seconds; a timeout is counted, reported, and the held command used."""
        p = self.params
        if self.state.index % max(int(p["control_period"]), 1) == 0:
            need = int(round(self.state.t * 1e9))
            deadline = time.monotonic() + p["command_timeout"]
            while self.last_command_ns < need and rclpy.ok():
                if time.monotonic() > deadline:
                    self.command_timeouts += 1
                    msg = (f"no control command stamped t = {self.state.t:.6g} s within "
                           f"{p['command_timeout']:g} s wall; holding the last one")
                    self.get_logger().warn(msg, throttle_duration_sec=1.0)
                    self._diagnose(level=1, message=msg)
                    break
                rclpy.spin_once(self, timeout_sec=0.05)  # returns when the command arrives
                if self.paused:
                    return
        self.advance()

    def _diagnose(self, level: int = 0, message: str = "running"):
        wall = max(time.monotonic() - self.wall_start, 1e-9)
        self.pub_diag.publish(messages.diagnostics(self.state.t, self.get_name(), {
            "step": self.state.index, "sim_time_s": f"{self.state.t:.6f}",
            "real_time_factor": f"{self.state.t / wall:.4f}", "solver_iterations": self.iterations,
            "relative_residual": f"{self.residual:.3e}", "rejected_commands": self.rejected,
            "command_timeouts": self.command_timeouts, "pace": self.params["pace"],
            "aero_mode": "none" if self.case.aero is None else self.params["aero_mode"],
            "aero_exchanges": 0 if self.link is None else self.link.exchanges,
            "aero_wait_s": "0" if self.link is None else f"{self.link.wait_s:.4f}",
            "aero_startup_exchanges": 0 if self.link is None else self.link.startup_exchanges,
            "wall_step_s": f"{self.wall_step_s:.4f}", "wall_publish_s": f"{self.wall_publish_s:.4f}",
            **self._coupling_figures(), **(self.pacer.summary() if self.pacer is not None else {})},
            level, message))

    def _coupling_figures(self) -> dict:
        c = partitioned.coupling_of(self.system)
        if c is None:
            return {}
        return {"aero_coupling": self.params["aero_coupling"], "aero_linearizations": c.linearizations,
                "aero_predicted_steps": c.predicted, "aero_linearization_error": f"{c.linearization_error:.3e}",
                "aero_linearization_error_max": f"{c.linearization_error_max:.3e}",
                "aero_drift_tolerance": f"{c.drift_tolerance:.3e}"}


def _stations(case) -> dict:
    """Named stations for loads/external: '<member>/tip', '<member>/root' (plain 'tip'/'root' when
    the structure has one member) and the case's point loads by name -> (member index, s)."""
    out = {}
    ms = case.structure.members
    for i, m in enumerate(ms):
        out[f"{m.name}/tip"] = (i, m.length)
        out[f"{m.name}/root"] = (i, 0.0)
        if len(ms) == 1:
            out["tip"] = (i, m.length)
            out["root"] = (i, 0.0)
    for pl in case.point_loads:
        out[pl.name] = (pl.member, pl.s)
    return out


def run(node: SolverNode):
    """The node's loop: spin callbacks and advance as the pacing asks, until the run is over."""
    p = node.params
    while rclpy.ok() and node.pub_poses.get_subscription_count() < p["wait_for_subscribers"]:
        rclpy.spin_once(node, timeout_sec=0.05)
    topics = list(node.pubs)
    if node.link is not None:
        topics.append("aero/state")  # published by the aero node, recorded all the same

    def heard(t):
        pub = node.pubs.get(t)
        return (pub.get_subscription_count() if pub else node.count_subscribers(node.resolve_topic_name(t))) > 0

    while rclpy.ok() and p["wait_for_all_topics"] and not all(heard(t) for t in topics):
        rclpy.spin_once(node, timeout_sec=0.05)
    if p["pace"] == "lockstep" and p["lockstep_trigger"] == "command":
        # the controller must hear the initial state and be heard before the first period
        deadline = time.monotonic() + p["aero_startup_timeout"]
        topic = node.resolve_topic_name("control_surfaces/command")
        while rclpy.ok() and time.monotonic() < deadline and not (
                node.count_publishers(topic) > 0 and node.gauge_subscribers() > 0):
            rclpy.spin_once(node, timeout_sec=0.05)
    node.publish_initial()
    node.wall_start = time.monotonic()  # the real-time factor counts from the first step, not from start-up
    if p["pace"] == "realtime":
        node.pacer = Pacer(p["rate"], node.dt, node.state.t)
    pacer = node.pacer
    # everything built so far lives as long as the node: out of the cyclic collector's way, so a full
    # collection does not stall a step (measured: 10-20 ms pauses every few hundred steps without it)
    gc.collect()
    gc.freeze()

    def spin(timeout):
        rclpy.spin_once(node, timeout_sec=timeout)

    while rclpy.ok() and not node.finished:
        pace = p["pace"]
        idle = node.paused or (pace == "lockstep" and node.pending == 0 and p["lockstep_trigger"] == "service")
        if pace == "realtime" and not idle:
            if node.rate_changed:  # re-anchor the pacing at the new rate (or after a pause)
                pacer.anchor(p["rate"], node.state.t)
                node.rate_changed = False
            t_next = node.state.t + node.dt
            if not pacer.wait_for(t_next, spin):
                continue  # callbacks served; not due yet
            pacer.released_at(t_next)
            node.advance()
            pacer.finished(t_next)
            spin(0.0)
            continue
        # spin_once returns as soon as a callback is ready: a long timeout costs no latency where only
        # callbacks make progress (lock-step, paused), and saves a busy loop
        spin(0.05 if idle else 0.0)
        if node.paused:
            node.rate_changed = True  # realtime: re-anchor when resumed, do not catch up
            continue
        if pace == "lockstep":
            if p["lockstep_trigger"] == "command":
                node.advance_on_command()
                continue
            while node.pending > 0 and not node.finished:
                node.pending -= 1
                node.advance()
            continue
        node.advance()
    if node.failed is None:
        node._diagnose(message="finished")
    # let the last messages leave before the process ends
    for _ in range(20):
        if not rclpy.ok():
            break
        rclpy.spin_once(node, timeout_sec=0.01)


def main(args=None):
    rclpy.init(args=args)
    try:
        node = SolverNode()
    except ConfigError as e:
        print(f"strainbeam solver_node: error: {e}", flush=True)
        rclpy.shutdown()
        return 2
    except (partitioned.CouplingError, solvers.SolverError, ga.ConvergenceError) as e:
        print(f"strainbeam solver_node: error: initial state: {e}", flush=True)
        rclpy.shutdown()
        return 3
    try:
        run(node)
        return 0 if node.failed is None else 3
    except KeyboardInterrupt:
        return 130
    except ExternalShutdownException:
        # SIGTERM (or another owner) shut the context down while the loop was waiting in spin_once: a
        # requested stop, not a failure (the run's outputs so far are published)
        return 0 if node.failed is None else 3
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    import sys

    sys.exit(main())
