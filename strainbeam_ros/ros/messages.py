"""Message conversion, in one place: core results -> ROS messages, ROS commands -> core inputs.

Every stamp is simulated time from integer nanoseconds (frames.sim_time); every pose and
vector is converted to REP-103 axes by frames.py.  Tested on its own (tests/ros/test_messages.py).
"""
from __future__ import annotations

import array
import bisect
import importlib
import math
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion, Twist, Vector3
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from . import frames


class UnknownMessageType(LookupError):
    """A type name that is malformed or not installed here."""


def message_class(type_name: str):
    """The Python class of `pkg/msg/Type` (or the older `pkg/Type`); UnknownMessageType otherwise."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise UnknownMessageType(f"not a message type name: {type_name!r}")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[2])
    except (ImportError, AttributeError):
        raise UnknownMessageType(f"message type {type_name} is not installed") from None


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (the inverse of stamp())."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp(t: float) -> Time:
    sec, nsec = frames.sim_time(t)
    return Time(sec=sec, nanosec=nsec)


def header(t: float, frame_id: str) -> Header:
    return Header(stamp=stamp(t), frame_id=frame_id)


def clock(t: float) -> Clock:
    return Clock(clock=stamp(t))


def _pose(p, q) -> Pose:
    return Pose(position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def poses(positions_G: np.ndarray, rotations_G: np.ndarray) -> list:
    """[geometry_msgs/Pose] of node positions (Nn, 3) and frames (Nn, 3, 3) (columns w_x, w_y, w_z) in
    the paper's G axes; built once per step and shared by the messages that carry node poses."""
    p = frames.vector_to_ros(positions_G).tolist()
    q = frames.quaternion_xyzw(frames.rotation_to_ros(rotations_G)).tolist()
    return [Pose(position=Point(x=a[0], y=a[1], z=a[2]), orientation=Quaternion(x=b[0], y=b[1], z=b[2], w=b[3]))
            for a, b in zip(p, q)]


def pose_array(t: float, positions_G: np.ndarray, rotations_G: np.ndarray, frame_id: str,
               pose_list: list | None = None) -> PoseArray:
    """Node poses as geometry_msgs/PoseArray (`pose_list`: from poses(), when already built)."""
    if pose_list is None:
        pose_list = poses(positions_G, rotations_G)
    return PoseArray(header=header(t, frame_id), poses=pose_list)


def odometry(t: float, P_B: np.ndarray, C_GB: np.ndarray, v_G: np.ndarray, w_B: np.ndarray,
             world: str, body: str) -> Odometry:
    """Body state: pose of B in G, twist in the child (body) frame as nav_msgs/Odometry specifies."""
    msg = Odometry(header=header(t, world), child_frame_id=body)
    msg.pose.pose = _pose(frames.vector_to_ros(P_B), frames.quaternion_xyzw(frames.rotation_to_ros(C_GB)))
    v_body = frames.vector_to_ros(C_GB.T @ np.asarray(v_G, float))
    w_body = frames.vector_to_ros(np.asarray(w_B, float))
    msg.twist.twist = Twist(linear=Vector3(x=float(v_body[0]), y=float(v_body[1]), z=float(v_body[2])),
                            angular=Vector3(x=float(w_body[0]), y=float(w_body[1]), z=float(w_body[2])))
    return msg


def body_state_from_odometry(msg) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """nav_msgs/Odometry as odometry() builds it -> (t s, P_B in G, C_GB (B -> G), v_B in B, omega_B in B), the
    paper's axes (B_x right wing, B_y forward, B_z up): what a controller reads of the body."""
    from ..core.rigid_body import quat_to_matrix

    o = msg.pose.pose.orientation
    R_ros = quat_to_matrix(np.array([o.w, o.x, o.y, o.z], float))
    p, v, w = msg.pose.pose.position, msg.twist.twist.linear, msg.twist.twist.angular
    return (stamp_ns(msg.header.stamp) * 1e-9, frames.vector_from_ros(np.array([p.x, p.y, p.z])),
            frames.rotation_from_ros(R_ros), frames.vector_from_ros(np.array([v.x, v.y, v.z])),
            frames.vector_from_ros(np.array([w.x, w.y, w.z])))


def tf_message(t: float, parent: str, children, rows: np.ndarray):
    """tf2_msgs/TFMessage: one TransformStamped per child frame of `parent`; rows (n, 7) = translation
    (x, y, z) and rotation (qx, qy, qz, qw) of each child in the parent, REP-103 axes."""
    from geometry_msgs.msg import Transform, TransformStamped
    from tf2_msgs.msg import TFMessage

    out = []
    for child, r in zip(children, np.asarray(rows, float)):
        tr = Transform(translation=Vector3(x=float(r[0]), y=float(r[1]), z=float(r[2])),
                       rotation=Quaternion(x=float(r[3]), y=float(r[4]), z=float(r[5]), w=float(r[6])))
        out.append(TransformStamped(header=header(t, parent), child_frame_id=child, transform=tr))
    return TFMessage(transforms=out)


def joint_state(t: float, names, positions, velocities):
    """sensor_msgs/JointState of the control surfaces (deflections rad, rates rad/s) or of the engines
    (thrust/state: thrust N, its rate N/s), no effort."""
    from sensor_msgs.msg import JointState

    return JointState(header=header(t, ""), name=list(names), position=[float(x) for x in positions],
                      velocity=[float(x) for x in velocities], effort=[])


def marker_array(t: float, frame_id: str, markers):
    """visualization_msgs/MarkerArray as marker_array_cdr() builds it, from typed Marker objects."""
    from builtin_interfaces.msg import Duration
    from std_msgs.msg import ColorRGBA
    from visualization_msgs.msg import Marker, MarkerArray

    out = []
    for name, ident, kind, scale, color, points, colors in markers:
        m = Marker(header=header(t, frame_id), ns=name, id=int(ident), type=int(kind), action=0,
                   lifetime=Duration(sec=0, nanosec=0), frame_locked=False)
        m.scale = Vector3(x=float(scale[0]), y=float(scale[1]), z=float(scale[2]))
        f32 = np.asarray(color, np.float32)
        m.color = ColorRGBA(r=float(f32[0]), g=float(f32[1]), b=float(f32[2]), a=float(f32[3]))
        m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in np.asarray(points, float)]
        if colors is not None:
            m.colors = [ColorRGBA(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3]))
                        for c in np.asarray(colors, np.float32)]
        out.append(m)
    return MarkerArray(markers=out)


class CommandError(ValueError):
    """A command message that cannot be applied; the node logs and counts it, and keeps simulating."""


@dataclass(frozen=True)
class InputLimits:
    """What one command may carry (the solver node's parameters max_load_force, max_load_moment,
    max_deflection_rate; the run's end for stamps).  Beyond them a command is rejected and counted, so
    no single message can end a run; inf: no limit."""
    max_force: float = math.inf  # N, |force| of one load
    max_moment: float = math.inf  # N m, |moment| of one load
    max_deflection_rate: float = math.inf  # rad/s, |velocity| of a JointState entry
    latest_ns: int | None = None  # sim time (ns) of the run's end: a later stamp could never apply


def _seconds(ns: int) -> str:
    """Integer ns as exact decimal seconds (2147483647, 0.3)."""
    sec, nsec = divmod(ns, 1_000_000_000)
    return f"{sec}.{nsec:09d}".rstrip("0").rstrip(".")


def check_stamp(stamp, limits: InputLimits | None) -> int:
    """A command's stamp in ns; CommandError when it lies after the run's end (it could never apply:
    sec = 2^31 - 1 would hold a load, or satisfy every command lock-step wait, for ever)."""
    ns = stamp_ns(stamp)
    if limits is not None and limits.latest_ns is not None and ns > limits.latest_ns:
        raise CommandError(f"stamped t = {_seconds(ns)} s, after the run's end at t = {_seconds(limits.latest_ns)} s "
                           f"(sim time; 0 = now)")
    return ns


def deflections_from_joint_state(msg, surfaces: dict, limits: InputLimits | None = None) -> dict:
    """sensor_msgs/JointState -> {surface: (delta, delta_dot)}.  `surfaces` maps names to (min, max).
    Rejects unknown names, NaN/Inf, mismatched array lengths, deflections beyond the limits, rates
    beyond limits.max_deflection_rate and stamps after limits.latest_ns.  header.frame_id is not read
    (a joint's deflection has no frame)."""
    check_stamp(msg.header.stamp, limits)
    names = list(msg.name)
    pos = list(msg.position)
    vel = list(msg.velocity)
    if len(pos) != len(names) or (vel and len(vel) != len(names)):
        raise CommandError(f"JointState arrays have lengths name {len(names)}, position {len(pos)}, "
                           f"velocity {len(vel)}")
    max_rate = math.inf if limits is None else limits.max_deflection_rate
    out = {}
    for i, n in enumerate(names):
        if n not in surfaces:
            raise CommandError(f"unknown control surface {n!r} (known: {', '.join(surfaces) or 'none'})")
        d = float(pos[i])
        dd = float(vel[i]) if vel else 0.0
        if not (math.isfinite(d) and math.isfinite(dd)):
            raise CommandError(f"non-finite command for {n!r}")
        lo, hi = surfaces[n]
        if not lo <= d <= hi:
            raise CommandError(f"deflection {d:g} rad of {n!r} is outside its limits [{lo:g}, {hi:g}]")
        if abs(dd) > max_rate:
            raise CommandError(f"deflection rate {dd:g} rad/s of {n!r} exceeds max_deflection_rate = {max_rate:g} rad/s")
        out[n] = (d, dd)
    return out


def thrust_from_joint_state(msg, engines, limits: InputLimits | None = None) -> dict:
    """sensor_msgs/JointState of thrust/command -> {engine: thrust N} (position; velocity and effort are not
    read).  `engines` are the case's engine names.  Rejects unknown names, NaN/Inf, a position array not
    as long as the names, a stamp after limits.latest_ns, and a frame id: a magnitude has none (its
    direction is the case's, in the local frame w).  Values beyond an engine's limits are not refused here:
    the engine saturates them (core.thrust)."""
    if msg.header.frame_id:
        raise CommandError(f"frame {msg.header.frame_id!r}: a thrust command takes an empty frame_id (the "
                           f"magnitude acts along the engine's direction in the local frame w)")
    check_stamp(msg.header.stamp, limits)
    names, pos = list(msg.name), list(msg.position)
    if len(pos) != len(names):
        raise CommandError(f"JointState arrays have lengths name {len(names)}, position {len(pos)}")
    out = {}
    for n, v in zip(names, pos):
        if n not in engines:
            raise CommandError(f"unknown engine {n!r} (known: {', '.join(engines) or 'none'})")
        v = float(v)
        if not math.isfinite(v):
            raise CommandError(f"non-finite thrust for {n!r}")
        out[n] = v
    return out


class SequenceGaps:
    """Messages of one publisher that never reached a callback: gaps in its publication sequence
    numbers (rclpy's MessageInfo).  A subscription queue that overflowed drops the oldest samples
    without any event; the gap after them counts them.  Counted from a publisher's first message taken
    on; a number at or below the last one starts over (a new publisher)."""

    def __init__(self):
        self.last: int | None = None
        self.missing = 0

    def seen(self, seq) -> int:
        """The messages missing before this one (0 when seq is None: the middleware has no numbers)."""
        if seq is None:
            return 0
        gap = seq - self.last - 1 if self.last is not None and seq > self.last else 0
        self.last = seq
        self.missing += gap
        return gap

    def restart(self):
        """Publishers came or went: the next number starts a new count (numbers of different
        publishers interleave, and rclpy does not say whose a message is)."""
        self.last = None


class Held:
    """A stamped command that holds from its stamp on until a later one takes over (loads/external,
    wind/command): the value in force at a time, and those stamped later waiting their turn (at most
    `capacity`, so a flood of future stamps cannot grow without bound)."""

    def __init__(self, capacity: int = 1000):
        self.capacity = capacity
        self.current = None
        self.pending: list = []  # [(stamp ns, arrival, value)], sorted
        self._arrivals = 0

    def put(self, ns: int, value, now_ns: int):
        """A command stamped ns, arriving at sim time now_ns (stamped at or before it: in force at once)."""
        if ns <= now_ns:
            self.current = value
            return
        if len(self.pending) >= self.capacity:
            raise CommandError(f"{len(self.pending)} commands stamped later than now are already waiting (the limit)")
        self._arrivals += 1
        bisect.insort(self.pending, (ns, self._arrivals, value), key=lambda e: e[:2])

    def at(self, ns: int):
        """The value in force at sim time ns (a later arrival with the same stamp wins)."""
        k = bisect.bisect_right(self.pending, ns, key=lambda e: e[0])
        if k:
            self.current = self.pending[k - 1][2]
            del self.pending[:k]
        return self.current


def beam_state(t: float, step: int, eps, eps_dot, q, qd, modal: bool, positions_G, rotations_G,
               node_vel_G, node_omega_G, member_names, member_node_counts, iterations: int, residual: float,
               frame_id: str, pose_list: list | None = None):
    """strainbeam_msgs/BeamState: strains (Eq. 2, element-major), modal coordinates (Eq. 18) when modal,
    node poses and velocities (REP-103 axes)."""
    from strainbeam_msgs.msg import BeamState

    if pose_list is None:
        pose_list = poses(positions_G, rotations_G)
    v = frames.vector_to_ros(node_vel_G).tolist()
    w = frames.vector_to_ros(node_omega_G).tolist()
    msg = BeamState(header=header(t, frame_id), step=int(step),
                    strain=_f64(eps), strain_rate=_f64(eps_dot),
                    modal_coordinates=_f64(q) if modal else [],
                    modal_velocities=_f64(qd) if modal else [],
                    node_poses=pose_list,
                    node_velocities=[Twist(linear=Vector3(x=a[0], y=a[1], z=a[2]), angular=Vector3(x=b[0], y=b[1], z=b[2]))
                                     for a, b in zip(v, w)],
                    member_names=list(member_names), member_node_counts=[int(n) for n in member_node_counts],
                    solver_iterations=int(iterations), residual=float(residual))
    return msg


def strain_gauges(t: float, names, readings, true_values, valid, frame_id: str):
    """(StrainGaugeArray, [StrainGauge per gauge]) — invalid gauges carry NaN and valid = False."""
    from strainbeam_msgs.msg import StrainGauge, StrainGaugeArray

    h = header(t, frame_id)
    each = [StrainGauge(header=h, name=n, strain=float(r), true_strain=float(x), valid=bool(ok))
            for n, r, x, ok in zip(names, readings, true_values, valid)]
    return StrainGaugeArray(header=h, gauges=each), each


def diagnostics(t: float, node_name: str, values: dict, level: int = 0, message: str = "running"):
    """diagnostic_msgs/DiagnosticArray with one status of key/value pairs."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    st = DiagnosticStatus(level=bytes([level]), name=node_name, message=message, hardware_id="strainbeam",
                          values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    return DiagnosticArray(header=header(t, ""), status=[st])


# ---- coupling protocol solver <-> aero node (core.aero.partitioned) ----

def _f64(x) -> array.array:
    """numpy -> the array.array('d') a float64[] field holds (bulk copy, no per-element Python floats)."""
    a = array.array("d")
    a.frombytes(np.ascontiguousarray(x, dtype=float).tobytes())
    return a


def _packed_maps():
    """Signed permutations (index, sign) taking a packed strip motion row (24, core.aero.partitioned order)
    and a (force, moment) row (6) from the paper's body axes to REP-103 axes: out[j] = sign[j] * in[index[j]]
    (exact: components are only permuted and negated)."""
    def motion_to_ros(a):  # (n, 24) paper -> ros
        R = frames.rotation_to_ros(a[:, :9].reshape(-1, 3, 3)).reshape(-1, 9)
        return np.concatenate([R, frames.vector_to_ros(a[:, 9:].reshape(-1, 3)).reshape(a.shape[0], -1)], axis=1)

    def signed(M):
        idx = np.argmax(np.abs(M), axis=1)
        return idx, M[np.arange(M.shape[0]), idx]

    mot = signed(motion_to_ros(np.eye(24)).T)
    load = signed(frames.vector_to_ros(np.eye(6).reshape(-1, 3)).reshape(6, 6).T)
    return mot, load


_MOTION_MAP, _LOAD_MAP = _packed_maps()


def motion_rows_to_ros(a: np.ndarray) -> np.ndarray:
    """(n, 24) packed strip motions, paper body axes -> REP-103 axes."""
    i, sg = _MOTION_MAP
    return np.asarray(a, float)[:, i] * sg


def motion_rows_from_ros(a: np.ndarray) -> np.ndarray:
    i, sg = _MOTION_MAP
    out = np.empty_like(np.asarray(a, float))
    out[:, i] = a * sg
    return out


def jacobian_to_ros(J: np.ndarray) -> np.ndarray:
    """(n, 6, 24) d(force, moment)/d(motion), paper body axes -> REP-103 axes (J_ros = L J M^T)."""
    (mi, ms), (li, ls) = _MOTION_MAP, _LOAD_MAP
    return J[:, li][:, :, mi] * ls[None, :, None] * ms[None, None, :]


def jacobian_from_ros(J: np.ndarray) -> np.ndarray:
    (mi, ms), (li, ls) = _MOTION_MAP, _LOAD_MAP
    out = np.empty_like(J)
    out[np.ix_(np.arange(J.shape[0]), li, mi)] = J * ls[None, :, None] * ms[None, None, :]
    return out


def strip_motion(req, sequence: int, frame_id: str) -> bytes:
    """core LoadRequest -> strainbeam_msgs/StripMotion as CDR bytes (REP-103 axes of the body frame), written
    from the arrays (the coupling's every-step message: no typed message object)."""
    m = req.motion
    w = Cdr()
    w.header(_ns(req.t), frame_id)
    w.u8(int(req.kind))
    w.u8(1 if req.predict else 0)
    w.u64(int(sequence))
    w.u64(int(req.step))
    w.f64(float(req.t))
    w.f64(float(req.dt))
    if m is None:  # a COMMIT of the last trial carries no motion
        for _ in range(6):
            w.u32(0)
        w.doubles(np.zeros(9))
        w.u32(0)
        w.u32(0)
        w.u32(0)
        return w.bytes()
    w.f64_seq(frames.rotation_to_ros(m.R).reshape(-1))
    for v in (m.p, m.v, m.acc, m.omega, m.omega_dot):
        w.f64_seq(frames.vector_to_ros(v).reshape(-1))
    w.doubles(frames.rotation_to_ros(req.C_BG).reshape(-1))
    defl = req.deflections or {}
    w.strings(list(defl))
    w.f64_seq([d for d, _ in defl.values()])
    w.f64_seq([r for _, r in defl.values()])
    return w.bytes()


def load_request(data: bytes):
    """strainbeam_msgs/StripMotion CDR bytes -> (sequence, core LoadRequest) (exact inverse of strip_motion)."""
    from ..core.aero.partitioned import COMMIT, LoadRequest
    from ..core.aero.strips import StripMotion

    r = CdrReader(data)
    r.header()
    kind, predict = r.u8(), bool(r.u8())
    sequence, step = r.u64(), r.u64()
    t, dt = r.f64(), r.f64()
    rot = r.f64_seq()
    vec = [r.f64_seq().reshape(-1, 3) for _ in range(5)]
    attitude = r.doubles(9)
    names = r.strings()
    defl = {n: (float(d), float(v)) for n, d, v in zip(names, r.f64_seq(), r.f64_seq())}
    if kind == COMMIT and not len(rot):
        return sequence, LoadRequest(COMMIT, step, t, dt, None, np.eye(3))
    p, v, acc, omega, omega_dot = (frames.vector_from_ros(x) for x in vec)
    motion = StripMotion(R=frames.rotation_from_ros(rot.reshape(-1, 3, 3)), p=p, v=v, omega=omega, acc=acc,
                         omega_dot=omega_dot)
    C_BG = frames.rotation_from_ros(attitude.reshape(3, 3))
    return sequence, LoadRequest(kind, step, t, dt, motion, C_BG, defl or None, predict=predict)


def strip_loads(t: float, sequence: int, step: int, loads=None, error: str = "", frame_id: str = "") -> bytes:
    """core StripLoads (or an error) -> strainbeam_msgs/StripLoads as CDR bytes.  A linearized answer's
    step and time (a predicted one is for the next step) come from `loads`."""
    lin = loads is not None and loads.jacobian is not None
    if lin:
        step, t = loads.step, loads.t
    w = Cdr()
    w.header(_ns(t), frame_id)
    w.u64(int(sequence))
    w.u64(int(step))
    w.f64(float(t))
    w.u8(1 if loads is not None else 0)
    w.string(error)
    if loads is None:
        w.f64_seq(np.zeros(0))
        w.f64_seq(np.zeros(0))
    else:
        w.f64_seq(frames.vector_to_ros(loads.force).reshape(-1))
        w.f64_seq(frames.vector_to_ros(loads.moment).reshape(-1))
    if lin:
        w.f64_seq(jacobian_to_ros(loads.jacobian).reshape(-1))
        w.f64_seq(motion_rows_to_ros(loads.point).reshape(-1))
    else:
        w.f64_seq(np.zeros(0))
        w.f64_seq(np.zeros(0))
    w.f64(math.nan if loads is None else float(loads.linearization_error))
    return w.bytes()


def loads_from_msg(data: bytes):
    """strainbeam_msgs/StripLoads CDR bytes -> (sequence, error or None, core StripLoads or None) (exact
    inverse of strip_loads)."""
    from ..core.aero.partitioned import LOAD_WIDTH, MOTION_WIDTH, StripLoads

    r = CdrReader(data)
    r.header()
    sequence, step, t = r.u64(), r.u64(), r.f64()
    ok, error = bool(r.u8()), r.string()
    force = frames.vector_from_ros(r.f64_seq().reshape(-1, 3))
    moment = frames.vector_from_ros(r.f64_seq().reshape(-1, 3))
    J, point = r.f64_seq(), r.f64_seq()
    lin_error = r.f64()
    if not ok:
        return sequence, error, None
    if not len(J):
        return sequence, None, StripLoads(force=force, moment=moment, linearization_error=lin_error)
    return sequence, None, StripLoads(force, moment, jacobian_from_ros(J.reshape(-1, LOAD_WIDTH, MOTION_WIDTH)),
                                      motion_rows_from_ros(point.reshape(-1, MOTION_WIDTH)), step, t, lin_error)


def aero_state(t: float, member: str, strip_s, inflow, states_per_strip: int, aev, speed: float):
    """strainbeam_msgs/AeroState of one lifting member from an AeroEvaluation (per-strip values)."""
    from strainbeam_msgs.msg import AeroState

    drag = np.einsum("ki,ki->k", aev.strip_forces, aev.a1_y)
    lift = np.einsum("ki,ki->k", aev.strip_forces, aev.a1_z)
    moment = np.einsum("ki,ki->k", aev.strip_moments, aev.w_x)
    return AeroState(header=header(t, member), inflow=_f64(inflow), states_per_strip=int(states_per_strip),
                     strip_positions=_f64(strip_s), angle_of_attack=_f64(aev.alpha), lift=_f64(lift),
                     moment=_f64(moment), drag=_f64(drag), freestream_speed=float(speed))


def strip_subset(aev, on):
    """The per-strip fields of an AeroEvaluation restricted to strips `on` (one member's)."""
    from dataclasses import fields, replace

    per_strip = {f.name: getattr(aev, f.name)[on] for f in fields(aev)
                 if f.name not in ("node_forces", "node_moments", "inflow_residual")}
    return replace(aev, **per_strip)


def applied_loads_from_msg(msg, stations: dict, limits: InputLimits | None = None, frame_prefix: str = "",
                           members=(), names: str = "world") -> list:
    """strainbeam_msgs/ExternalLoadArray -> [core.structure.AppliedLoad].  `stations` maps names to
    (member index, s).  Dead loads are in the world frame (REP-103 axes, converted to G here);
    follower loads in the local frame (w_x, w_y, w_z) as the message documents.  Rejects a header
    frame other than `<frame_prefix>world` or empty (`members`: the other known frames, named in the
    reason), unknown stations or members, s off the member, NaN/Inf, a |force| or |moment| beyond
    `limits`, a stamp after the run's end."""
    from ..core.structure import AppliedLoad

    err = frames.frame_error(msg.header.frame_id, frame_prefix, members, names=names)
    if err:
        raise CommandError(f"{err}; dead loads are in the world frame, follower loads in the local frame w")
    check_stamp(msg.header.stamp, limits)
    lim = limits or InputLimits()
    members_at = {}
    for name, (mi, s) in stations.items():
        if name.endswith("/tip"):
            members_at[name[:-4]] = (mi, s)
    out = []
    for i, ld in enumerate(msg.loads):
        f = np.array([ld.force.x, ld.force.y, ld.force.z], float)
        m = np.array([ld.moment.x, ld.moment.y, ld.moment.z], float)
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(m)) and math.isfinite(ld.s)):
            raise CommandError(f"load {i}: non-finite force, moment or s")
        if np.linalg.norm(f) > lim.max_force:
            raise CommandError(f"load {i}: |force| = {np.linalg.norm(f):.6g} N exceeds max_load_force = "
                               f"{lim.max_force:g} N")
        if np.linalg.norm(m) > lim.max_moment:
            raise CommandError(f"load {i}: |moment| = {np.linalg.norm(m):.6g} N m exceeds max_load_moment = "
                               f"{lim.max_moment:g} N m")
        if ld.station:
            if ld.station not in stations:
                raise CommandError(f"load {i}: unknown station {ld.station!r} (known: {', '.join(sorted(stations))})")
            mi, s = stations[ld.station]
        else:
            if ld.member:
                if ld.member not in members_at:
                    raise CommandError(f"load {i}: unknown member {ld.member!r} (known: {', '.join(members_at)})")
                mi, length = members_at[ld.member]
            elif len(members_at) == 1:
                mi, length = next(iter(members_at.values()))
            else:
                raise CommandError(f"load {i}: name a member or a station (the structure has several members)")
            if not 0.0 <= ld.s <= length:
                raise CommandError(f"load {i}: s = {ld.s:g} m is off the member (0 to {length:g} m)")
            s = float(ld.s)
        if not ld.follower:
            f, m = frames.vector_from_ros(f), frames.vector_from_ros(m)
        out.append(AppliedLoad(mi, s, tuple(f), tuple(m), bool(ld.follower)))
    return out


def applied_loads_from_wrench(msg, station: str, stations: dict, limits: InputLimits | None = None,
                              frame_prefix: str = "", members=(), names: str = "world") -> list:
    """geometry_msgs/WrenchStamped of loads/wrench/<station> -> [core.structure.AppliedLoad]: a dead force
    and torque at the station, in the frame of its header (`<frame_prefix>world` or empty: REP-103 world
    axes), under the rules and limits of loads/external (it is read as a one-load ExternalLoadArray)."""
    from strainbeam_msgs.msg import ExternalLoad, ExternalLoadArray

    load = ExternalLoad(station=station, force=msg.wrench.force, moment=msg.wrench.torque, follower=False)
    return applied_loads_from_msg(ExternalLoadArray(header=msg.header, loads=[load]), stations, limits,
                                  frame_prefix, members, names)


def wind_from_msg(msg, world: str | None = None, members=(), limits: InputLimits | None = None,
                  names: str = "world") -> tuple[int, np.ndarray]:
    """geometry_msgs/Vector3Stamped (world frame, REP-103 axes, m/s) -> (start time ns, wind in G).
    Rejects NaN/Inf, a stamp after the run's end, and frames other than `world` (the prefixed world
    frame) or empty; without `world`, any frame id ending in 'world'."""
    v = np.array([msg.vector.x, msg.vector.y, msg.vector.z], float)
    if not np.all(np.isfinite(v)):
        raise CommandError("non-finite wind")
    fid = msg.header.frame_id
    if world is None:
        if fid and not fid.endswith(frames.WORLD_FRAME):
            raise CommandError(f"wind must be given in the world frame, got frame {fid!r}")
    else:
        err = frames.frame_error(fid, world[:-len(frames.FRAME_NAMES[names][0])], members, names=names)
        if err:
            raise CommandError(f"wind must be given in the world frame: {err}")
    return check_stamp(msg.header.stamp, limits), frames.vector_from_ros(v)


# ---- serialized outputs: CDR bytes straight from numpy (no per-element Python objects) ----
#
# What the solver publishes every step is written here as the XCDR1 little-endian bytes rclpy's
# serialize_message would make (`Publisher.publish(bytes)` sends them as they are, the offline bag
# writes them), from whole arrays: a PoseArray of 41 nodes is one tobytes() instead of 41 Pose, Point
# and Quaternion objects.  Alignment is relative to the payload after the 4-byte encapsulation
# header; padding is zero (rclpy's is left uninitialized).  tests/ros/test_serialized_messages.py
# decodes every one with rclpy and compares it with the typed builders above.

_ENCAPSULATION = b"\x00\x01\x00\x00"
_ZEROS = bytes(8)


class Cdr:
    """An XCDR1 little-endian writer of the few shapes the outputs need."""

    __slots__ = ("parts", "n")

    def __init__(self):
        self.parts = [_ENCAPSULATION]
        self.n = 0

    def _put(self, b: bytes, align: int):
        pad = -self.n % align
        if pad:
            self.parts.append(_ZEROS[:pad])
            self.n += pad
        self.parts.append(b)
        self.n += len(b)

    def u8(self, v: int):
        self._put(bytes((v,)), 1)

    def u32(self, v: int):
        self._put(int(v).to_bytes(4, "little"), 4)

    def u64(self, v: int):
        self._put(int(v).to_bytes(8, "little"), 8)

    def f64(self, v: float):
        self._put(np.float64(v).tobytes(), 8)

    def string(self, s: str):
        b = s.encode()
        self._put((len(b) + 1).to_bytes(4, "little"), 4)
        self.parts.append(b + b"\x00")
        self.n += len(b) + 1

    def strings(self, items):
        self.u32(len(items))
        for s in items:
            self.string(s)

    def doubles(self, a):
        """float64[N] (fixed): the values, aligned."""
        self._put(np.ascontiguousarray(a, dtype="<f8").tobytes(), 8)

    def f64_seq(self, a):
        """float64[] (or a sequence of structs of doubles, rows of a 2-D array): count, then the values."""
        a = np.ascontiguousarray(a, dtype="<f8")
        self.u32(a.shape[0] if a.ndim else 1)
        if a.size:
            self._put(a.tobytes(), 8)

    def floats(self, a):
        """float32 values (fixed count), aligned."""
        self._put(np.ascontiguousarray(a, dtype="<f4").tobytes(), 4)

    def i32(self, v: int):
        self._put(int(v).to_bytes(4, "little", signed=True), 4)

    def u32_seq(self, a):
        a = np.ascontiguousarray(a, dtype="<u4")
        self.u32(a.size)
        if a.size:
            self._put(a.tobytes(), 4)

    def header(self, ns: int, frame_id: str):
        sec, nsec = divmod(ns, 1_000_000_000)
        self._put(int(sec).to_bytes(4, "little", signed=True) + int(nsec).to_bytes(4, "little"), 4)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


class CdrReader:
    """The reader of what Cdr writes (XCDR1 little endian): the coupling's replies are parsed from the
    bytes with numpy views, not deserialized into message objects."""

    __slots__ = ("b", "o")

    def __init__(self, data: bytes):
        self.b = data
        self.o = 4  # after the encapsulation header

    def _align(self, n: int):
        self.o += -(self.o - 4) % n

    def u8(self) -> int:
        v = self.b[self.o]
        self.o += 1
        return v

    def u32(self) -> int:
        self._align(4)
        v = int.from_bytes(self.b[self.o:self.o + 4], "little")
        self.o += 4
        return v

    def u64(self) -> int:
        self._align(8)
        v = int.from_bytes(self.b[self.o:self.o + 8], "little")
        self.o += 8
        return v

    def f64(self) -> float:
        self._align(8)
        v = float(np.frombuffer(self.b, "<f8", 1, self.o)[0])
        self.o += 8
        return v

    def string(self) -> str:
        n = self.u32()
        s = bytes(self.b[self.o:self.o + n - 1]).decode()
        self.o += n
        return s

    def strings(self) -> list:
        return [self.string() for _ in range(self.u32())]

    def doubles(self, n: int) -> np.ndarray:
        self._align(8)
        a = np.frombuffer(self.b, "<f8", n, self.o)
        self.o += 8 * n
        return a

    def f64_seq(self) -> np.ndarray:
        n = self.u32()
        return self.doubles(n) if n else np.zeros(0)

    def header(self) -> tuple:
        self._align(4)
        sec = int.from_bytes(self.b[self.o:self.o + 4], "little", signed=True)
        nsec = int.from_bytes(self.b[self.o + 4:self.o + 8], "little")
        self.o += 8
        return sec * 1_000_000_000 + nsec, self.string()


def _ns(t: float) -> int:
    sec, nsec = frames.sim_time(t)
    return sec * 1_000_000_000 + nsec


def pose_rows(positions_G: np.ndarray, rotations_G: np.ndarray) -> np.ndarray:
    """(Nn, 7) geometry_msgs/Pose fields (x, y, z, qx, qy, qz, qw) in REP-103 axes (see poses())."""
    return np.concatenate([frames.vector_to_ros(positions_G),
                           frames.quaternion_xyzw(frames.rotation_to_ros(rotations_G))], axis=1)


def pose_array_cdr(t: float, rows: np.ndarray, frame_id: str) -> bytes:
    """geometry_msgs/PoseArray from pose_rows(), serialized."""
    w = Cdr()
    w.header(_ns(t), frame_id)
    w.f64_seq(rows)
    return w.bytes()


def odometry_cdr(t: float, P_B, C_GB, v_G, w_B, world: str, body: str) -> bytes:
    """nav_msgs/Odometry as odometry() builds it, serialized."""
    w = Cdr()
    w.header(_ns(t), world)
    w.string(body)
    pose = np.concatenate([frames.vector_to_ros(P_B), frames.quaternion_xyzw(frames.rotation_to_ros(C_GB))])
    w.doubles(np.concatenate([pose, np.zeros(36)]))
    v_body = frames.vector_to_ros(np.asarray(C_GB).T @ np.asarray(v_G, float))
    w.doubles(np.concatenate([v_body, frames.vector_to_ros(np.asarray(w_B, float)), np.zeros(36)]))
    return w.bytes()


def tf_message_cdr(t: float, parent: str, children, rows: np.ndarray) -> bytes:
    """tf2_msgs/TFMessage as tf_message() builds it, serialized."""
    w = Cdr()
    ns = _ns(t)
    rows = np.asarray(rows, float)
    w.u32(len(rows))
    for child, r in zip(children, rows):
        w.header(ns, parent)
        w.string(child)
        w.doubles(r)
    return w.bytes()


def joint_state_cdr(t: float, names, positions, velocities) -> bytes:
    """sensor_msgs/JointState as joint_state() builds it, serialized."""
    w = Cdr()
    w.header(_ns(t), "")
    w.strings(list(names))
    w.f64_seq(np.asarray(positions, float).reshape(-1))
    w.f64_seq(np.asarray(velocities, float).reshape(-1))
    w.u32(0)
    return w.bytes()


# visualization_msgs/Marker types the beam's markers use
MARKER_LINE_STRIP, MARKER_LINE_LIST, MARKER_SPHERE_LIST, MARKER_TRIANGLE_LIST = 4, 5, 7, 11


def marker_array_cdr(t: float, frame_id: str, markers) -> bytes:
    """visualization_msgs/MarkerArray of ADD markers, serialized.  markers: (ns, id, type, scale (3,), color
    (4,) RGBA, points (n, 3) REP-103, colors (n, 4) RGBA or None) each; pose identity (points in frame_id),
    lifetime 0, no texture, text or mesh."""
    w = Cdr()
    ns = _ns(t)
    w.u32(len(markers))
    for name, ident, kind, scale, color, points, colors in markers:
        w.header(ns, frame_id)
        w.string(name)
        w.i32(ident)
        w.i32(kind)
        w.i32(0)  # ADD
        w.doubles(_IDENTITY_POSE)
        w.doubles(scale)
        w.floats(color)
        w.i32(0)
        w.u32(0)  # lifetime: forever (replaced by the next array)
        w.u8(0)  # frame_locked
        w.f64_seq(np.asarray(points, float).reshape(-1, 3))
        c = np.zeros((0, 4)) if colors is None else np.asarray(colors, float)
        w.u32(len(c))
        if len(c):
            w.floats(c)
        w.string("")  # texture_resource
        w.header(0, "")  # texture: sensor_msgs/CompressedImage
        w.string("")
        w.u32(0)
        w.u32(0)  # uv_coordinates
        w.string("")  # text
        w.string("")  # mesh_resource
        w.string("")  # mesh_file: filename, data
        w.u32(0)
        w.u8(0)  # mesh_use_embedded_materials
    return w.bytes()


_IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def beam_state_cdr(t: float, step: int, eps, eps_dot, q, qd, modal: bool, rows, node_vel_G, node_omega_G,
                   member_names, member_node_counts, iterations: int, residual: float, frame_id: str) -> bytes:
    """strainbeam_msgs/BeamState as beam_state() builds it (node poses from pose_rows()), serialized."""
    w = Cdr()
    w.header(_ns(t), frame_id)
    w.u64(step)
    w.f64_seq(eps)
    w.f64_seq(eps_dot)
    w.f64_seq(q if modal else np.zeros(0))
    w.f64_seq(qd if modal else np.zeros(0))
    w.f64_seq(rows)
    w.f64_seq(np.concatenate([frames.vector_to_ros(node_vel_G), frames.vector_to_ros(node_omega_G)], axis=1))
    w.strings(list(member_names))
    w.u32_seq(member_node_counts)
    w.u32(iterations)
    w.f64(residual)
    return w.bytes()


def _gauge(w: Cdr, ns: int, frame_id: str, name: str, reading: float, true_value: float, valid: bool):
    w.header(ns, frame_id)
    w.string(name)
    w.f64(reading)
    w.f64(true_value)
    w.u8(1 if valid else 0)


def strain_gauges_cdr(t: float, names, readings, true_values, valid, frame_id: str) -> tuple[bytes, list]:
    """(StrainGaugeArray, [StrainGauge per gauge]) as strain_gauges() builds them, serialized."""
    ns = _ns(t)
    rows = list(zip(names, np.asarray(readings, float).tolist(), np.asarray(true_values, float).tolist(),
                    [bool(v) for v in valid]))
    arr = Cdr()
    arr.header(ns, frame_id)
    arr.u32(len(rows))
    each = []
    for n, r, x, ok in rows:
        _gauge(arr, ns, frame_id, n, r, x, ok)
        one = Cdr()
        _gauge(one, ns, frame_id, n, r, x, ok)
        each.append(one.bytes())
    return arr.bytes(), each


def clock_cdr(t: float) -> bytes:
    w = Cdr()
    sec, nsec = frames.sim_time(t)
    w._put(int(sec).to_bytes(4, "little", signed=True) + int(nsec).to_bytes(4, "little"), 4)
    return w.bytes()


def aero_state_cdr(t: float, member: str, strip_s, inflow, states_per_strip: int, aev, speed: float) -> bytes:
    """strainbeam_msgs/AeroState as aero_state() builds it, serialized."""
    w = Cdr()
    w.header(_ns(t), member)
    w.f64_seq(np.asarray(inflow, float).reshape(-1))
    w.u32(states_per_strip)
    w.f64_seq(strip_s)
    w.f64_seq(aev.alpha)
    w.f64_seq(np.einsum("ki,ki->k", aev.strip_forces, aev.a1_z))
    w.f64_seq(np.einsum("ki,ki->k", aev.strip_moments, aev.w_x))
    w.f64_seq(np.einsum("ki,ki->k", aev.strip_forces, aev.a1_y))
    w.f64(speed)
    return w.bytes()
