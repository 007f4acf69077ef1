"""What the service publishes for one solver state, built in one place.

The solver node publishes these messages; `strainbeam simulate --out` (ros/offline.py)
serializes the very same ones into a bag without a ROS graph, so a recorded lock-step
launch and an offline run hold the same topics, types and bytes.  The aero node's
aero/state comes from `aero_states` here too.
"""
from __future__ import annotations

import numpy as np

from ..core import kinematics, sensors, solvers
from ..core.aero.strips import control_links, surface_deflections
from ..core.thrust import scheduled
from ..io.trail import Trail
from . import frames, messages

# topic -> message type, for every topic a run publishes (strain_gauges/<name> added per gauge)
TOPIC_TYPES = {
    "beam/poses": "geometry_msgs/msg/PoseArray",
    "body/odom": "nav_msgs/msg/Odometry",
    "beam/state": "strainbeam_msgs/msg/BeamState",
    "strain_gauges": "strainbeam_msgs/msg/StrainGaugeArray",
    "aero/state": "strainbeam_msgs/msg/AeroState",
    "/clock": "rosgraph_msgs/msg/Clock",
    # tf (relative names: /tf and /tf_static in the root namespace, per run under a namespace, as tf2
    # listeners are remapped for multi-robot graphs): world -> body at every step, body -> each member's
    # root once per run (transient local)
    "tf": "tf2_msgs/msg/TFMessage",
    "tf_static": "tf2_msgs/msg/TFMessage",
    "joint_states": "sensor_msgs/msg/JointState",  # the control surfaces' deflections, when the case has any
    "thrust/state": "sensor_msgs/msg/JointState",  # the engines' applied thrust (N) and rate (N/s), if any
    "beam/markers": "visualization_msgs/msg/MarkerArray",  # the beam in any ROS 3-D viewer, MARKER_RATE_HZ
}
MARKER_RATE_HZ = 30.0  # of sim time: beam/markers goes with every k-th state, k = round(1 / (30 Hz dt))
GAUGE_TYPE = "strainbeam_msgs/msg/StrainGauge"
LATCHED = ("tf_static",)  # published once per run (and after a reset): transient-local, depth 1


OUTPUT_DEPTH = 1000  # samples a reliable writer keeps for a reader that lags (a recorder on a loaded machine)


def publisher_qos(topic: str):
    """The QoS the solver offers on `topic`: reliable, volatile, keeping the last OUTPUT_DEPTH samples (a
    reliable writer drops the oldest unacknowledged sample beyond its depth: with depth 10 a recorder
    lagging 10 steps behind a fast run lost states); the LATCHED topics transient local with depth 1, so
    a late subscriber (RViz, a recorder) still gets the static frames."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if topic in LATCHED:
        return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=OUTPUT_DEPTH, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                      durability=DurabilityPolicy.VOLATILE)


def topic_types(case, aero_published: bool) -> dict:
    out = {k: v for k, v in TOPIC_TYPES.items() if k != "aero/state" or aero_published}
    if not case.gauges:
        del out["strain_gauges"]
    if case.aero is None or not case.aero.control_surfaces:
        del out["joint_states"]
    if not case.thrust:
        del out["thrust/state"]
    for g in case.gauges:
        out[f"strain_gauges/{g.name}"] = GAUGE_TYPE
    return out


class Outputs:
    """Message builder and the virtual gauges' electronics (their state advances every step)."""

    def __init__(self, case, system, frame_prefix: str = "", embedded_aero=None, frame_names: str = "world"):
        self.case = case
        self.system = system
        self.tip = system.asm.tip_node(case.tip_member)
        self.world, self.body = frames.frame_ids(frame_prefix, frame_names)
        self.embedded_aero = embedded_aero  # publish aero/state from the solver's own model (embedded mode)
        self.control_links = control_links(system.asm, case.aero) if case.aero is not None else {}
        self.path = Trail()  # the body's positions in the world frame (beam/markers' body_path)
        self._members = None  # (member names, node counts) of beam/state
        self._gauge_matrix = None  # noise-free readings = this @ eps (sensors.reading_matrix)
        self.marker_every = max(1, int(round(1.0 / (MARKER_RATE_HZ * case.transient.dt))))
        self.reset(0.0)

    def reset(self, t0: float):
        self.gauge_state = sensors.GaugeBank.init_state(self.case.gauges, t0)
        self.gauge_output = None
        self.static_due = True  # tf_static goes out with the first state after a (re)start
        self.path.reset()

    @property
    def member_frames(self) -> tuple:
        """(frame ids, (n, 7) rows): each member's undeformed root frame in the body frame (its root
        position and orientation; for a member hung from another, where the joint puts it on the undeformed
        parent), REP-103 axes.  The frame id is the member's name, as aero/state uses it for its strip
        positions."""
        asm = self.system.asm
        G = asm.undeformed_frames()[list(asm.node_offsets)]
        rows = np.concatenate([frames.vector_to_ros(G[:, 0:3, 3]),
                               frames.quaternion_xyzw(frames.rotation_to_ros(G[:, 0:3, 0:3]))], axis=1)
        return [m.name for m in asm.structure.members], rows

    def _surfaces(self, deflections) -> tuple:
        """(names, deflections rad, rates rad/s) the control surfaces hold: the commanded ones, the case's
        own deflection (clipped to its limits) for the others, as the aerodynamics applies them."""
        d = surface_deflections(self.case.aero, self.control_links, deflections)
        return [cs.name for cs in self.case.aero.control_surfaces], list(d[:, 0]), list(d[:, 1])

    def _engines(self, t: float, thrust) -> tuple:
        """(names, thrust N, rate N/s over the last step) of the engines: `thrust` = (applied, rate) of the
        solver node's actuators (core.thrust), or without one the case's schedule, as `simulate` applies it."""
        names = [th.name for th in self.case.thrust]
        if thrust is not None:
            return names, thrust[0], thrust[1]
        dt = self.case.transient.dt
        now = scheduled(self.case, t)
        return names, now, (now - scheduled(self.case, t - dt)) / dt

    def _markers(self, a, s) -> list:
        """beam/markers' content (messages.marker_array_cdr tuples), REP-103 axes in the world frame:
        each member's reference line coloured by its bending strain (|kappa| of the node's element over
        the largest in the message: blue 0 to red 1), the lifting members' surfaces (leading and trailing
        edge at every node, along w_y), the gauges (yellow), where this process has the strip loads,
        the aerodynamic force per strip (green lines, the largest drawn 10 % of the span long), and for a
        free body the path of B's origin since the start (cyan, io/trail.py: at most 500 points)."""
        asm = self.system.asm
        P = frames.vector_to_ros(a["nodes_G"])
        wy = frames.vector_to_ros(a["R_G"][:, :, 1])
        eps = np.asarray(a["ev"].eps, float).reshape(-1, 4)
        kappa = np.hypot(eps[:, 2], eps[:, 3])
        span = max(sum(m.length for m in asm.structure.members), 1e-9)
        out = []
        # a chain's first 1 + 2 n nodes are its element ends and midpoints, root to tip (point-load stations
        # follow them)
        line = [(off, 1 + 2 * ch.n_elements) for off, ch in zip(asm.node_offsets, asm.chains)]
        for mi, (sl, (off, n), ch) in enumerate(zip(asm.eps_slices, line, asm.chains)):
            k = kappa[sl.start // 4 + np.minimum(np.arange(n) // 2, ch.n_elements - 1)]
            u = k / max(float(kappa.max()), 1e-300)
            colors = np.stack([u, np.zeros_like(u), 1.0 - u, np.ones_like(u)], axis=1)
            out.append(("reference_line", mi, messages.MARKER_LINE_STRIP, (0.01 * span, 0.0, 0.0),
                        (1.0, 1.0, 1.0, 1.0), P[off:off + n], colors))
        aero = self.case.aero
        if aero is not None:
            for mi in aero.members:
                off, n = line[mi]
                c, ax = aero.chord_of(mi), aero.reference_axis_of(mi)  # the member's planform
                le = P[off:off + n] + ax * c * wy[off:off + n]
                te = P[off:off + n] - (1.0 - ax) * c * wy[off:off + n]
                tri = np.stack([le[:-1], te[:-1], le[1:], te[:-1], te[1:], le[1:]], axis=1).reshape(-1, 3)
                out.append(("surface", mi, messages.MARKER_TRIANGLE_LIST, (1.0, 1.0, 1.0), (0.7, 0.7, 0.75, 0.6),
                            tri, None))
        if self.case.gauges:
            pts = []
            for g in self.case.gauges:
                (off, n), ch = line[g.member], asm.chains[g.member]
                x = g.s / ch.ds * 2.0  # in half elements from the root
                i = min(int(x), n - 2)
                pts.append(P[off + i] + (x - i) * (P[off + i + 1] - P[off + i]))
            d = 0.02 * span
            out.append(("gauges", 0, messages.MARKER_SPHERE_LIST, (d, d, d), (1.0, 0.85, 0.0, 1.0), np.array(pts),
                        None))
        if "aero" in a:
            _, aev = a["aero"]
            m = self.embedded_aero
            F = frames.vector_to_ros(np.asarray(aev.strip_forces) @ np.asarray(a["C"]).T)
            big = max(float(np.max(np.linalg.norm(F, axis=1))), 1e-300) if len(F) else 1.0
            start = P[m.strip_node]
            seg = np.stack([start, start + (0.1 * span / big) * F], axis=1).reshape(-1, 3)
            out.append(("lift", 0, messages.MARKER_LINE_LIST, (0.005 * span, 0.0, 0.0), (0.1, 0.8, 0.1, 1.0), seg,
                        None))
        path = self.path.points()
        if self.system.n_body and len(path) >= 2:
            out.append(("body_path", 0, messages.MARKER_LINE_STRIP, (0.005 * span, 0.0, 0.0), (0.0, 0.8, 0.9, 1.0),
                        path, None))
        return out

    def _latched(self) -> bool:
        """Whether tf_static goes with this state (once after each reset; serialized() marks it sent)."""
        due, self.static_due = self.static_due, False
        return due

    def update_gauges(self, t: float, ev):
        """Advance the gauge electronics (filters, sampling, delay) to the state at t."""
        if not self.case.gauges:
            return
        if self._gauge_matrix is None:
            asm = self.system.asm
            self._gauge_matrix = sensors.reading_matrix(self.case.gauges, [m.length for m in asm.structure.members],
                                                        [m.elements for m in asm.structure.members],
                                                        [sl.start for sl in asm.eps_slices])
        true = self._gauge_matrix @ ev.eps
        self.gauge_state, read, valid = sensors.GaugeBank.update(self.case.gauges, self.gauge_state, t, true)
        self.gauge_output = (read, true, valid)

    def _arrays(self, s, ev, deflections):
        """What one state's messages carry, as arrays (paper axes; the builders convert)."""
        system = self.system
        if ev is None:
            ev = system.evaluate(s.q, s.qd, s.u, s.pose, s.t, with_mass=False)
        _, nodes_G, _ = solvers.outputs(system, s, self.tip, ev)
        C = s.pose.C_GB
        R_G = C @ ev.kin.G[:, 0:3, 0:3]
        beta = s.u[:6] if system.n_body else np.zeros(6)
        # node velocities (inertial, in G): relative h rates plus the body's motion
        hd = ev.kin.h_dot_rel.reshape(-1, 4, 3)
        G = ev.kin.G
        omega = kinematics.angular_rate(G[:, 0:3, 0:3], hd[:, 1:4])
        vel = hd[:, 0] + beta[0:3] + np.cross(beta[3:6], G[:, 0:3, 3])
        a = dict(ev=ev, nodes_G=nodes_G, R_G=R_G, C=C, beta=beta, vel_G=vel @ C.T, omega_G=(omega + beta[3:6]) @ C.T)
        if system.n_body:
            self.path.add(s.t, frames.vector_to_ros(s.pose.P_B))
        if self.embedded_aero is not None:
            am = self.embedded_aero
            # loads at the step's accelerations (apparent mass included), as the aero node reports them
            x = np.concatenate([s.qdd, s.u_dot])
            acc = ev.h_acc0 + ev.h_accelerations(x) if ev.h_acc0 is not None else None
            lam = s.u[system.n_body:]
            a["aero"] = (lam, am.loads(am.strip_motion(ev.kin, beta[:system.n_body], acc), lam, s.t, C.T, deflections,
                                       P_B=s.pose.P_B))
        return a

    def messages(self, s, ev, iterations: int, residual: float, deflections=None, thrust=None) -> list:
        """[(topic, message)] for the state s (ev: its evaluation), in publishing order (typed messages,
        one Python object per element: the reference serialized() is checked against)."""
        system = self.system
        a = self._arrays(s, ev, deflections)
        ev, nodes_G, R_G, C, beta = a["ev"], a["nodes_G"], a["R_G"], a["C"], a["beta"]
        t = s.t
        pose_list = messages.poses(nodes_G, R_G)
        out = [("beam/poses", messages.pose_array(t, nodes_G, R_G, self.world, pose_list))]
        out.append(("body/odom", messages.odometry(t, s.pose.P_B, C, C @ beta[0:3], beta[3:6], self.world,
                                                   self.body)))
        asm = system.asm
        out.append(("beam/state", messages.beam_state(
            t, s.index, ev.eps, ev.eps_dot, s.q, s.qd, system.T is not None, nodes_G, R_G, a["vel_G"],
            a["omega_G"], [m.name for m in asm.structure.members], [c.n_nodes for c in asm.chains],
            iterations, residual, self.world, pose_list)))
        if self.case.gauges and self.gauge_output is not None:
            arr, each = messages.strain_gauges(t, [g.name for g in self.case.gauges], *self.gauge_output,
                                               self.world)
            out.append(("strain_gauges", arr))
            out.extend((f"strain_gauges/{g.name}", m) for g, m in zip(self.case.gauges, each))
        if "aero" in a:
            lam, aev = a["aero"]
            out.extend(("aero/state", m) for m in aero_states(self.case, self.embedded_aero, t, lam, aev))
        out.append(("tf", messages.tf_message(t, self.world, [self.body], self._body_row(s, C))))
        if self.static_due:  # the reference leaves publishing it to serialized()
            out.append(("tf_static", messages.tf_message(t, self.body, *self.member_frames)))
        if self.case.aero is not None and self.case.aero.control_surfaces:
            out.append(("joint_states", messages.joint_state(t, *self._surfaces(deflections))))
        if self.case.thrust:
            out.append(("thrust/state", messages.joint_state(t, *self._engines(t, thrust))))
        if s.index % self.marker_every == 0:
            out.append(("beam/markers", messages.marker_array(t, self.world, self._markers(a, s))))
        out.append(("/clock", messages.clock(t)))
        return out

    @staticmethod
    def _body_row(s, C) -> np.ndarray:
        """(1, 7): B's pose in the world frame, REP-103 axes (the transform world -> body)."""
        return np.concatenate([frames.vector_to_ros(s.pose.P_B),
                               frames.quaternion_xyzw(frames.rotation_to_ros(C))])[None]

    def serialized(self, s, ev, iterations: int, residual: float, deflections=None, thrust=None) -> list:
        """[(topic, CDR bytes)]: the same messages as messages(), serialized straight from the arrays
        (what the solver node publishes and the offline bag writes)."""
        system = self.system
        a = self._arrays(s, ev, deflections)
        ev, nodes_G, R_G, C, beta = a["ev"], a["nodes_G"], a["R_G"], a["C"], a["beta"]
        t = s.t
        rows = messages.pose_rows(nodes_G, R_G)
        out = [("beam/poses", messages.pose_array_cdr(t, rows, self.world)),
               ("body/odom", messages.odometry_cdr(t, s.pose.P_B, C, C @ beta[0:3], beta[3:6], self.world,
                                                   self.body))]
        if self._members is None:
            asm = system.asm
            self._members = ([m.name for m in asm.structure.members], [c.n_nodes for c in asm.chains])
        out.append(("beam/state", messages.beam_state_cdr(
            t, s.index, ev.eps, ev.eps_dot, s.q, s.qd, system.T is not None, rows, a["vel_G"], a["omega_G"],
            *self._members, iterations, residual, self.world)))
        if self.case.gauges and self.gauge_output is not None:
            arr, each = messages.strain_gauges_cdr(t, [g.name for g in self.case.gauges], *self.gauge_output,
                                                   self.world)
            out.append(("strain_gauges", arr))
            out.extend((f"strain_gauges/{g.name}", m) for g, m in zip(self.case.gauges, each))
        if "aero" in a:
            lam, aev = a["aero"]
            out.extend(("aero/state", m) for m in aero_states_cdr(self.case, self.embedded_aero, t, lam, aev))
        out.append(("tf", messages.tf_message_cdr(t, self.world, [self.body], self._body_row(s, C))))
        if self._latched():
            out.append(("tf_static", messages.tf_message_cdr(t, self.body, *self.member_frames)))
        if self.case.aero is not None and self.case.aero.control_surfaces:
            out.append(("joint_states", messages.joint_state_cdr(t, *self._surfaces(deflections))))
        if self.case.thrust:
            out.append(("thrust/state", messages.joint_state_cdr(t, *self._engines(t, thrust))))
        if s.index % self.marker_every == 0:
            out.append(("beam/markers", messages.marker_array_cdr(t, self.world, self._markers(a, s))))
        out.append(("/clock", messages.clock_cdr(t)))
        return out


def aero_states(case, model, t: float, lam, aev) -> list:
    """One strainbeam_msgs/AeroState per lifting member."""
    out = []
    for mi in case.aero.members:
        on = np.nonzero(model.strip_member == mi)[0]
        out.append(messages.aero_state(t, case.structure.members[mi].name, model.strip_s[on],
                                       np.asarray(lam).reshape(model.n_strips, model.N)[on].reshape(-1), model.N,
                                       messages.strip_subset(aev, on), case.aero.speed))
    return out


def aero_states_cdr(case, model, t: float, lam, aev) -> list:
    """aero_states(), serialized."""
    out = []
    lam = np.asarray(lam).reshape(model.n_strips, model.N)
    for mi in case.aero.members:
        on = np.nonzero(model.strip_member == mi)[0]
        out.append(messages.aero_state_cdr(t, case.structure.members[mi].name, model.strip_s[on],
                                           lam[on].reshape(-1), model.N, messages.strip_subset(aev, on),
                                           case.aero.speed))
    return out
