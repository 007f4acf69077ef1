"""A recorded run as arrays: beam, body, gauges, aerodynamics, control surfaces, external loads.

`load_run(bag)` reads a bag the solver node's topics were recorded into (found by message type,
so namespaces work) through bag_arrays' column decoder.  The `*_from_msg` functions give the same
arrays from one message by attribute access (an rclpy message, or an mcap_ros2-decoded one), so
the live rerun bridge and `strainbeam view` share everything after decoding.  All vectors are in
the messages' REP-103 axes (x forward, y left, z up); times in s of sim time.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .bag_arrays import TopicColumns, read_columns

NS = 1e-9
STRAINS = ("eps_x", "kappa_x", "kappa_y", "kappa_z")  # BeamState.strain order per element
STRAIN_LABELS = {"eps_x": "axial strain eps_x [-]", "kappa_x": "twist kappa_x [rad/m]",
                 "kappa_y": "flat bending curvature kappa_y [rad/m]",
                 "kappa_z": "edge bending curvature kappa_z [rad/m]"}
# paper axes -> REP-103 axes (ros/frames.py, repeated here because io must not import the ROS layer)
_R_ROS_PAPER = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

TYPES = {
    "beam": "strainbeam_msgs/msg/BeamState",
    "poses": "geometry_msgs/msg/PoseArray",
    "gauges": "strainbeam_msgs/msg/StrainGaugeArray",
    "aero": "strainbeam_msgs/msg/AeroState",
    "odom": "nav_msgs/msg/Odometry",
    "command": "sensor_msgs/msg/JointState",
    "loads": "strainbeam_msgs/msg/ExternalLoadArray",
}
# preferred topic (a suffix) when a bag has several of a type
SUFFIX = {"beam": "beam/state", "poses": "beam/poses", "gauges": "strain_gauges", "aero": "aero/state",
          "odom": "body/odom", "command": "control_surfaces/command", "loads": "loads/external"}


class RunError(ValueError):
    """A bag without the topics a view or plot needs."""


@dataclass
class Body:
    t: np.ndarray
    position: np.ndarray  # (T, 3)
    quat: np.ndarray  # (T, 4) x, y, z, w of B in the world frame


@dataclass
class Gauges:
    t: np.ndarray
    names: list[str]
    strain: np.ndarray  # (T, G) measured
    true_strain: np.ndarray  # (T, G)
    valid: np.ndarray  # (T, G) bool


@dataclass
class Aero:
    member: str
    t: np.ndarray
    s: np.ndarray  # (n,) strip positions along the member, m
    states_per_strip: int
    inflow: np.ndarray  # (T, n * states_per_strip), m/s
    alpha: np.ndarray  # (T, n), rad
    lift: np.ndarray  # (T, n), N/m
    moment: np.ndarray
    drag: np.ndarray
    speed: np.ndarray  # (T,), m/s

    @property
    def inflow0(self) -> np.ndarray:
        """lambda_0 (the first inflow state: mean induced velocity) per strip, (T, n)."""
        k = max(self.states_per_strip, 1)
        if self.states_per_strip == 0:
            return np.zeros_like(self.lift)
        return self.inflow.reshape(len(self.t), -1, k)[:, :, 0]


@dataclass
class Surfaces:
    t: np.ndarray
    names: list[str]
    deflection: np.ndarray  # (T, S), rad, trailing edge down positive


@dataclass
class LoadSet:
    t: float  # header stamp: from when the set applies
    frame_id: str
    loads: list[dict]  # station, member, s, force (3,), moment (3,), follower


@dataclass
class BeamRun:
    t: np.ndarray  # (T,) s
    positions: np.ndarray  # (T, N, 3) node positions, world frame
    quats: np.ndarray  # (T, N, 4) node frames w (x, y, z, w)
    member_names: list[str]
    member_node_counts: list[int]
    strain: np.ndarray | None = None  # (T, 4 E) BeamState.strain
    velocities: np.ndarray | None = None  # (T, N, 3) linear node velocities
    frame_id: str = "world"
    body: Body | None = None
    gauges: Gauges | None = None
    aero: dict[str, Aero] = field(default_factory=dict)
    surfaces: Surfaces | None = None
    loads: list[LoadSet] = field(default_factory=list)
    meta: dict = field(default_factory=dict)  # the bag's custom data
    case: object = None  # config.Case when known
    topics: dict[str, str] = field(default_factory=dict)  # role -> topic read

    @property
    def n_nodes(self) -> int:
        return self.positions.shape[1]

    @property
    def member_offsets(self) -> list[int]:
        return [int(x) for x in np.concatenate([[0], np.cumsum(self.member_node_counts)[:-1]])]

    @property
    def tip_node(self) -> int:
        m = self.case.tip_member if self.case is not None else 0
        return self.member_offsets[m] + self.member_node_counts[m] - 1

    def strain_component(self, name: str) -> np.ndarray:
        """(T, E) one strain of every element (eps_x, kappa_x, kappa_y or kappa_z)."""
        if self.strain is None:
            raise RunError("the bag has no beam/state (strains); only node poses were recorded")
        return self.strain[:, STRAINS.index(name)::4]


# ------------------------------------------------------------------ one message (attribute access)

def stamp_s(header) -> float:
    return header.stamp.sec + NS * header.stamp.nanosec


def _xyz(v) -> list:
    return [v.x, v.y, v.z]


def beam_from_msg(msg) -> dict:
    """BeamState -> t, positions (N, 3), quats (N, 4), velocities (N, 3), strain, names, counts."""
    return {"t": stamp_s(msg.header), "frame_id": msg.header.frame_id,
            "positions": np.array([_xyz(p.position) for p in msg.node_poses], float).reshape(-1, 3),
            "quats": np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                               for p in msg.node_poses], float).reshape(-1, 4),
            "velocities": np.array([_xyz(v.linear) for v in msg.node_velocities], float).reshape(-1, 3),
            "strain": np.asarray(msg.strain, float),
            "member_names": list(msg.member_names), "member_node_counts": [int(n) for n in msg.member_node_counts]}


def poses_from_msg(msg) -> dict:
    """PoseArray -> t, positions, quats (one member of all nodes)."""
    pos = np.array([_xyz(p.position) for p in msg.poses], float).reshape(-1, 3)
    return {"t": stamp_s(msg.header), "frame_id": msg.header.frame_id, "positions": pos,
            "quats": np.array([[p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                               for p in msg.poses], float).reshape(-1, 4),
            "velocities": None, "strain": None, "member_names": ["beam"], "member_node_counts": [len(pos)]}


def odom_from_msg(msg) -> dict:
    p = msg.pose.pose
    return {"t": stamp_s(msg.header), "position": np.array(_xyz(p.position), float),
            "quat": np.array([p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w], float)}


def gauges_from_msg(msg) -> dict:
    return {"t": stamp_s(msg.header), "names": [g.name for g in msg.gauges],
            "strain": np.array([g.strain for g in msg.gauges], float),
            "true_strain": np.array([g.true_strain for g in msg.gauges], float),
            "valid": np.array([bool(g.valid) for g in msg.gauges])}


def aero_from_msg(msg) -> dict:
    return {"t": stamp_s(msg.header), "member": msg.header.frame_id, "s": np.asarray(msg.strip_positions, float),
            "states_per_strip": int(msg.states_per_strip), "inflow": np.asarray(msg.inflow, float),
            "alpha": np.asarray(msg.angle_of_attack, float), "lift": np.asarray(msg.lift, float),
            "moment": np.asarray(msg.moment, float), "drag": np.asarray(msg.drag, float),
            "speed": float(msg.freestream_speed)}


def command_from_msg(msg) -> dict:
    return {"t": stamp_s(msg.header), "names": list(msg.name), "deflection": np.asarray(msg.position, float)}


def loads_from_msg(msg) -> LoadSet:
    return LoadSet(stamp_s(msg.header), msg.header.frame_id, [
        {"station": ld.station, "member": ld.member, "s": float(ld.s), "force": np.array(_xyz(ld.force), float),
         "moment": np.array(_xyz(ld.moment), float), "follower": bool(ld.follower)} for ld in msg.loads])


# ------------------------------------------------------------------ geometry

def quat_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) x, y, z, w -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def section_axes(quats: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w_x, w_y, w_z) of node frames in world axes.  The pose's rotation is the paper frame
    relabelled to REP-103 (frames.rotation_to_ros: R_rp R R_rp^T), so w_k = Q R_rp e_k:
    w_x = -Q e_y (along the reference line), w_y = Q e_x (toward the leading edge), w_z = Q e_z."""
    R = quat_matrix(quats)
    return -R[..., :, 1], R[..., :, 0], R[..., :, 2]


def node_arclength(run: BeamRun) -> np.ndarray:
    """(N,) arc length of each node from its member's root (see `arclength`)."""
    return arclength(run.positions[0], run.member_offsets, run.member_node_counts, run.case)


def arclength(positions0: np.ndarray, offsets, counts, case=None) -> np.ndarray:
    """(N,) arc length of each node from its member's root: the case's node stations when the case is
    known (and has as many nodes), else the length along the given reference line (positions0, one
    sample; the beam is nearly inextensible)."""
    n_nodes = len(positions0)
    if case is not None:
        from ..core import structure as stc

        asm = stc.assemble(case)
        if asm.n_nodes == n_nodes:
            return np.asarray(asm.node_s, float)
    out = np.zeros(n_nodes)
    for off, n in zip(offsets, counts):
        p = positions0[off:off + n]
        out[off:off + n] = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return out


def undeformed_positions(case) -> np.ndarray:
    """(N, 3) the case's undeformed node positions in the body frame (REP-103 axes)."""
    from ..core import structure as stc

    asm = stc.assemble(case)
    return stc.kinematics(asm, asm.eps0).p @ _R_ROS_PAPER.T


def undeformed_tip(case, n_nodes: int, tip_node: int) -> np.ndarray | None:
    """The case's undeformed tip position in the body frame (REP-103 axes), None if the node count differs."""
    p = undeformed_positions(case)
    if len(p) != n_nodes:
        return None
    return p[tip_node]


def point_on_member(run: BeamRun, s_nodes: np.ndarray, member: int, s: np.ndarray | float):
    """Reference-line points at arc lengths `s` of member `member`: positions (T, k, 3) and the section
    axes (w_x, w_y, w_z) of the nearest node, each (T, k, 3)."""
    off, n = run.member_offsets[member], run.member_node_counts[member]
    ss = s_nodes[off:off + n]
    s = np.atleast_1d(np.asarray(s, float))
    j = np.clip(np.searchsorted(ss, s) - 1, 0, n - 2)
    a = np.clip((s - ss[j]) / np.maximum(ss[j + 1] - ss[j], 1e-300), 0.0, 1.0)
    p0, p1 = run.positions[:, off + j], run.positions[:, off + j + 1]
    pos = p0 + a[None, :, None] * (p1 - p0)
    near = off + np.where(a < 0.5, j, j + 1)
    wx, wy, wz = section_axes(run.quats[:, near])
    return pos, wx, wy, wz


def member_index(run: BeamRun, name: str) -> int | None:
    return run.member_names.index(name) if name in run.member_names else None


def reference_tip(run: BeamRun) -> tuple[np.ndarray, str]:
    """The tip node's reference position in the body frame and what it is: the undeformed shape of the
    case when the case is known, else the first recorded sample."""
    if run.case is not None:
        ref = undeformed_tip(run.case, run.n_nodes, run.tip_node)
        if ref is not None:
            return ref, "undeformed"
    P, R = _body_at(run, np.array([run.t[0]]))
    return R[0].T @ (run.positions[0, run.tip_node] - P[0]), f"t = {run.t[0]:g} s"


def _body_at(run: BeamRun, t: np.ndarray):
    """Body position (T, 3) and rotation (T, 3, 3) at times t (held from the latest odometry)."""
    if run.body is None or len(run.body.t) == 0:
        return np.zeros((len(t), 3)), np.broadcast_to(np.eye(3), (len(t), 3, 3))
    k = np.clip(np.searchsorted(run.body.t, t + 1e-12) - 1, 0, len(run.body.t) - 1)
    return run.body.position[k], quat_matrix(run.body.quat[k])


def tip_displacement(run: BeamRun) -> tuple[np.ndarray, str]:
    """(T, 3) tip displacement in world axes from its reference (body-fixed), and the reference's name."""
    ref, what = reference_tip(run)
    P, R = _body_at(run, run.t)
    return run.positions[:, run.tip_node] - (P + R @ ref), what


def tip_velocity(run: BeamRun) -> np.ndarray:
    """(T, 3) tip velocity in world axes (recorded node velocities, else differentiated positions)."""
    if run.velocities is not None and run.velocities.shape[1] == run.n_nodes:
        return run.velocities[:, run.tip_node]
    p = run.positions[:, run.tip_node]
    if len(run.t) < 2:
        return np.zeros_like(p)
    return np.gradient(p, run.t, axis=0)


# ------------------------------------------------------------------ a whole bag

def bag_custom_data(bag) -> dict:
    """The rosbag2 custom_data of a bag folder (metadata.yaml), or of the file's rosbag2 record."""
    from .bag.reader import mcap_file

    p = Path(bag)
    info = None
    if p.is_dir() and (p / "metadata.yaml").is_file():
        try:
            info = yaml.safe_load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        except (yaml.YAMLError, KeyError, TypeError):
            info = None
    if info is None:
        from mcap.reader import make_reader

        try:
            with open(mcap_file(bag), "rb") as f:
                for rec in make_reader(f).iter_metadata():
                    if rec.name == "rosbag2":
                        info = yaml.safe_load(rec.metadata.get("serialized_metadata", "")) or {}
                        break
        except Exception:  # an unfinalized file has no summary to find the record by
            info = None
    data = (info or {}).get("custom_data") or {}
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


def case_from_meta(meta: dict, case: str | None = None, overrides=(), where: str = "the bag's case_yaml"):
    """The run's case: `case` if given, else the case the bag carries (custom data `case_yaml`: the
    resolved case text), else the bag's custom data `case` name (+ `overrides`, a JSON list) for older
    bags; None when none names one.  See io/case_data.py."""
    from .case_data import case_from_meta as _from_meta

    return _from_meta(meta, case, overrides, where)


def _pick(types: dict[str, str], role: str) -> str | None:
    hits = [t for t, ty in types.items() if ty == TYPES[role]]
    if not hits:
        return None
    pref = [t for t in hits if t.rstrip("/").endswith(SUFFIX[role])]
    return sorted(pref or hits, key=len)[0]


def topic_types(bag) -> dict[str, str]:
    from .bag import bag_info

    return {t.topic: t.type_name for t in bag_info(bag).topics}


def load_run(bag, case=None, overrides=(), need_beam: bool = True) -> BeamRun:
    """A bag as a BeamRun.  `case`: a case name/path (else the bag's custom data names it, or none)."""
    types = topic_types(bag)
    roles = {r: _pick(types, r) for r in TYPES}
    if roles["beam"] is None and roles["poses"] is None:
        raise RunError(f"no {TYPES['beam']} or {TYPES['poses']} topic (found: "
                       f"{', '.join(sorted(types)) or 'no topics'})")
    wanted = [roles[r] for r in roles if roles[r] and not (r == "poses" and roles["beam"])]
    cols = read_columns(bag, wanted)
    meta = bag_custom_data(bag)
    key = "beam" if roles["beam"] else "poses"
    bc = cols.get(roles[key])
    if bc is None or len(bc) == 0:
        raise RunError(f"{roles[key]} has no readable messages")
    run = _beam_columns(bc, key)
    run.meta = meta
    run.topics = {r: t for r, t in roles.items() if t and (r != "poses" or key == "poses")}
    run.case = case_from_meta(meta, case, overrides, f"{bag} (the case it carries)")
    if roles["odom"] in cols and len(cols[roles["odom"]]):
        c = cols[roles["odom"]]
        run.body = Body(c.stamps_ns() * NS, np.stack([c.array(f"pose.pose.position.{a}") for a in "xyz"], axis=1),
                        np.stack([c.array(f"pose.pose.orientation.{a}") for a in "xyzw"], axis=1))
    if roles["gauges"] in cols and len(cols[roles["gauges"]]):
        c = cols[roles["gauges"]]
        names = c.strings("gauges[*].name")
        run.gauges = Gauges(c.stamps_ns() * NS, list(names[0]), c.array("gauges[*].strain"),
                            c.array("gauges[*].true_strain"), c.array("gauges[*].valid").astype(bool))
    if roles["aero"] in cols and len(cols[roles["aero"]]):
        run.aero = _aero_columns(cols[roles["aero"]])
    if roles["command"] in cols and len(cols[roles["command"]]):
        run.surfaces = _surface_columns(cols[roles["command"]])
    if roles["loads"] in cols and len(cols[roles["loads"]]):
        run.loads = _load_sets(bag, roles["loads"])
    return run


def _beam_columns(c: TopicColumns, key: str) -> BeamRun:
    t = c.stamps_ns() * NS
    seq = "node_poses" if key == "beam" else "poses"
    pos = np.stack([c.array(f"{seq}[*].position.{a}") for a in "xyz"], axis=-1)
    quat = np.stack([c.array(f"{seq}[*].orientation.{a}") for a in "xyzw"], axis=-1)
    frame = c.strings("header.frame_id")[0]
    if key == "poses":
        return BeamRun(t, pos, quat, ["beam"], [pos.shape[1]], frame_id=frame)
    names = c.strings("member_names[*]")[0]
    counts = [int(x) for x in c.array("member_node_counts")[0]]
    if sum(counts) != pos.shape[1]:
        raise RunError(f"{c.topic}: member_node_counts {counts} do not add up to {pos.shape[1]} node poses")
    vel = np.stack([c.array(f"node_velocities[*].linear.{a}") for a in "xyz"], axis=-1)
    return BeamRun(t, pos, quat, list(names), counts, strain=c.array("strain"),
                   velocities=vel if vel.shape[1] == pos.shape[1] else None, frame_id=frame)


def _aero_columns(c: TopicColumns) -> dict[str, Aero]:
    members = np.array(c.strings("header.frame_id"))
    t = c.stamps_ns() * NS
    out = {}
    for m in dict.fromkeys(members):  # one AeroState per lifting member per step, on one topic
        on = np.nonzero(members == m)[0]
        sub = TopicColumns(c.topic, c.type_name, c.log_time_ns[on],
                           [g for g in _subset_groups(c, on)])
        out[str(m)] = Aero(str(m), t[on], sub.array("strip_positions")[0], int(sub.array("states_per_strip")[0]),
                           sub.array("inflow"), sub.array("angle_of_attack"), sub.array("lift"), sub.array("moment"),
                           sub.array("drag"), sub.array("freestream_speed"))
    return out


def _subset_groups(c: TopicColumns, rows: np.ndarray):
    """The groups of `c` restricted to message indices `rows` (renumbered 0..len(rows)-1)."""
    from .bag_arrays import _Group

    where = np.full(len(c), -1)
    where[rows] = np.arange(len(rows))
    for g in c.groups:
        keep = where[g.rows] >= 0
        if keep.any():
            yield _Group(g.layout, where[g.rows][keep], g.data[keep])


def _surface_columns(c: TopicColumns) -> Surfaces:
    """Control-surface commands; a message names some surfaces, the others hold their last value."""
    t = c.stamps_ns() * NS
    names_per = c.strings("name[*]")
    pos_per = c.ragged("position")
    names = list(dict.fromkeys(n for ns in names_per for n in ns))
    out = np.full((len(t), len(names)), np.nan)
    col = {n: i for i, n in enumerate(names)}
    last = np.full(len(names), np.nan)
    for k, (ns, ps) in enumerate(zip(names_per, pos_per)):
        for n, p in zip(ns, ps):
            last[col[n]] = p
        out[k] = last
    return Surfaces(t, names, np.nan_to_num(out, nan=0.0))


def _load_sets(bag, topic: str) -> list[LoadSet]:
    # few messages with nested strings and vectors: mcap_ros2's decoder is simplest here
    from mcap_ros2.decoder import DecoderFactory

    from .bag import read_messages

    dec = DecoderFactory().decoder_for("cdr", _schema_of(bag, topic))
    return [loads_from_msg(dec(m.data)) for m in read_messages(bag, topics=[topic])]


def _schema_of(bag, topic: str):
    from mcap.records import Schema

    from .bag.reader import topic_schemas

    found = topic_schemas(bag).get(topic)
    if found is None:
        raise RunError(f"no schema for {topic}")
    return Schema(id=0, name=found[0], encoding="ros2msg", data=found[1].encode())
