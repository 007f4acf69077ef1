"""A run in rerun: the beam in 3-D coloured by strain, gauges, body frame, loads, control surfaces,
time series, on a `sim_time` timeline in seconds, with a default blueprint.

`Scene` holds what does not change during a run (members, colour scale, the case's geometry) and
logs batches of samples with `send_columns`: the whole run at once for `strainbeam view`
(`convert`), a few samples at a time for the live bridge (ros/rerun_bridge.py), so both give the
same entities:

    world                    ViewCoordinates RIGHT_HAND_Z_UP (REP-103: x forward, y left, z up)
    world/beam               LineStrips3D: one segment per half element, coloured by the strain
    world/beam/nodes         Points3D labelled member[i];  world/beam/tip  the tip, labelled
    world/gauges             Points3D at the case's gauges, labelled with their names
    world/wing, world/surfaces/<name>   leading/trailing edge of every lifting member, flap outlines at their
                             deflection (case aero)
    world/body               Transform3D of the body frame (body/odom) with its axes
    world/path               LineStrips3D: the body's path up to each sample (io/trail.py: at most 500 points)
    world/aero/lift          Arrows3D: lift per strip (scaled), perpendicular to the relative wind
    world/loads              Arrows3D: loads/external forces at their stations
    plots/tip/{x,y,z}        tip displacement, m
    plots/gauges/<name>      gauge strain, microstrain
    plots/surfaces/<name>    control-surface deflection (commanded), deg
    plots/inflow/<member>/{root,mid,tip}   first Peters inflow state lambda_0 of a strip, m/s
"""
from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from . import beam_run as br
from .trail import Trail

APP_ID = "strainbeam"
TIMELINE = "sim_time"
STRAIN_DEFAULT = "kappa_y"

# diverging colour map (cool-warm) with a light middle, readable on the viewer's dark background
_CMAP = np.array([[59, 76, 192], [141, 176, 254], [221, 221, 221], [244, 154, 123], [180, 4, 38]], float)
COLORS = {"x": (230, 80, 80), "y": (90, 200, 90), "z": (80, 140, 255), "gauge": (255, 210, 40),
          "node": (200, 200, 200), "tip": (255, 255, 255), "lift": (80, 220, 120), "load": (255, 120, 40),
          "wing": (150, 150, 150), "surface": (255, 150, 40), "path": (0, 205, 230)}
SERIES = ((255, 210, 40), (80, 200, 255), (240, 90, 170), (140, 230, 90), (255, 140, 40), (170, 130, 255))


def viewer_binary() -> str:
    """The rerun viewer executable itself (the `rerun` on PATH is a Python wrapper that starts it)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec and spec.submodule_search_locations:
        exe = Path(list(spec.submodule_search_locations)[0]) / "rerun"
        if exe.is_file():
            return str(exe)
    return "rerun"


def strain_colors(values: np.ndarray, limit: float) -> np.ndarray:
    """Values -> RGBA uint8 on the diverging map, -limit blue, 0 grey, +limit red (clipped)."""
    x = np.clip(np.asarray(values, float) / (limit if limit > 0 else 1.0), -1.0, 1.0)
    u = (x + 1.0) * 0.5 * (len(_CMAP) - 1)
    i = np.clip(np.floor(u).astype(int), 0, len(_CMAP) - 2)
    f = (u - i)[..., None]
    rgb = _CMAP[i] * (1 - f) + _CMAP[i + 1] * f
    out = np.empty(x.shape + (4,), np.uint8)
    out[..., :3] = np.round(rgb)
    out[..., 3] = 255
    return out


def _time(t) -> list:
    return [rr.TimeColumn(TIMELINE, duration=np.asarray(t, float))]


def _held(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """values sampled at t_src, held (zero-order) at times t; rows before the first sample repeat it."""
    k = np.clip(np.searchsorted(t_src, t + 1e-12) - 1, 0, len(t_src) - 1)
    return values[k]


@dataclass
class Scene:
    """The fixed part of a view: members, strain colour scale, sizes, the case's geometry (optional)."""
    member_names: list[str]
    member_node_counts: list[int]
    node_s: np.ndarray  # (N,) arc length from each member's root
    span: float  # the longest member, m: sets line widths and arrow lengths
    strain: str = STRAIN_DEFAULT
    strain_limit: float = 0.0  # colour scale +-limit; 0: not known yet (grows with the data)
    lift_scale: float = 0.0  # m of arrow per N/m; 0: from the first lift seen
    load_scale: float = 0.0  # m per N
    tip_node: int = -1
    tip_reference: np.ndarray = field(default_factory=lambda: np.zeros(3))  # in the body frame
    tip_reference_name: str = "undeformed"
    case: object = None
    gauge_names: list[str] = field(default_factory=list)
    surface_names: list[str] = field(default_factory=list)
    aero_members: list[str] = field(default_factory=list)
    eye: tuple | None = None  # (camera position, look target) of the 3-D view, world frame
    trail: Trail = field(default_factory=Trail)  # the body's path so far (log_body)
    _links: dict | None = None  # the case's controls on its structure (surface_deflections)

    # ---------------------------------------------------------------- set-up

    @classmethod
    def from_run(cls, run: br.BeamRun, strain: str = STRAIN_DEFAULT) -> "Scene":
        """A scene for a whole recorded run: scales from the largest values of the run."""
        sc = cls.for_beam(run.member_names, run.member_node_counts, br.node_arclength(run), run.case, strain)
        sc.tip_node = run.tip_node
        sc.eye = camera_for(run.positions)
        sc.tip_reference, sc.tip_reference_name = br.reference_tip(run)
        if run.strain is not None:
            sc.strain_limit = _nice_limit(np.abs(run.strain_component(strain)).max())
        if run.aero:
            peak = max(np.abs(a.lift).max() for a in run.aero.values())
            sc.lift_scale = 0.12 * sc.span / peak if peak > 0 else 0.0
            sc.aero_members = list(run.aero)
        forces = [np.linalg.norm(ld["force"]) for ls in run.loads for ld in ls.loads]
        if forces and max(forces) > 0:
            sc.load_scale = 0.25 * sc.span / max(forces)
        sc.gauge_names = list(run.gauges.names) if run.gauges else []
        sc.surface_names = list(run.surfaces.names) if run.surfaces else []
        return sc

    @classmethod
    def for_beam(cls, member_names, member_node_counts, node_s, case=None, strain: str = STRAIN_DEFAULT) -> "Scene":
        if strain not in br.STRAINS:
            raise ValueError(f"unknown strain {strain!r} (one of {', '.join(br.STRAINS)})")
        node_s = np.asarray(node_s, float)
        span = float(node_s.max()) if node_s.size and node_s.max() > 0 else 1.0
        counts = [int(n) for n in member_node_counts]
        sc = cls(list(member_names), counts, node_s, span, strain, case=case)
        tip_member = case.tip_member if case is not None else 0
        sc.tip_node = sc.offsets[tip_member] + counts[tip_member] - 1
        if case is not None:
            sc.gauge_names = [g.name for g in case.gauges]
            if case.aero is not None:
                sc.surface_names = [c.name for c in case.aero.control_surfaces]
        return sc

    @property
    def offsets(self) -> list[int]:
        return [int(x) for x in np.concatenate([[0], np.cumsum(self.member_node_counts)[:-1]])]

    def _segment_elements(self) -> np.ndarray:
        """Element (global index) of each segment between consecutive nodes of a member: nodes 2k, 2k+1,
        2k+2 belong to element k, whose strains are constant along it."""
        out, e0 = [], 0
        for n in self.member_node_counts:
            out.append(e0 + np.arange(n - 1) // 2)
            e0 += (n - 1) // 2
        return np.concatenate(out) if out else np.zeros(0, int)

    def surface_deflections(self, commands: dict) -> dict:
        """{surface: (T,) rad} the aerodynamics applies, from commands {surface or control (aero.controls):
        (T,) rad, NaN before the first} (core.aero.strips.surface_deflections: a control drives its
        surfaces with its gains; an uncommanded surface keeps the case's deflection)."""
        from ..core import structure as stc
        from ..core.aero.strips import control_links, surface_deflections

        aero = self.case.aero
        if not commands:
            return {}
        if self._links is None:
            self._links = control_links(stc.assemble(self.case), aero) if aero.controls else {}
        T = len(next(iter(commands.values())))
        out = np.empty((T, len(aero.control_surfaces)))
        for k in range(T):
            now = {n: (float(v[k]), 0.0) for n, v in commands.items() if not np.isnan(v[k])}
            out[k] = surface_deflections(aero, self._links, now)[:, 0]
        return {cs.name: out[:, i] for i, cs in enumerate(aero.control_surfaces)}

    def _segment_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        a = np.concatenate([off + np.arange(n - 1) for off, n in zip(self.offsets, self.member_node_counts)])
        return a, a + 1

    @property
    def radius(self) -> float:
        """Line radius of the reference line, m."""
        return 0.009 * self.span

    @property
    def legend(self) -> str:
        lim = f"±{self.strain_limit:.3g}" if self.strain_limit > 0 else "auto"
        return f"beam coloured by {br.STRAIN_LABELS[self.strain]}, blue − / red + ({lim})"

    # ---------------------------------------------------------------- logging

    def log_static(self, rec: rr.RecordingStream) -> None:
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/body", rr.TransformAxes3D(0.08 * self.span), static=True)
        r = self.radius
        N = sum(self.member_node_counts)
        rec.log("world/beam/nodes", rr.Points3D.from_fields(
            labels=[f"{m}[{i}]" for m, n in zip(self.member_names, self.member_node_counts) for i in range(n)],
            show_labels=N <= 12, colors=[COLORS["node"]], radii=[0.7 * r]), static=True)
        rec.log("world/beam/tip", rr.Points3D.from_fields(labels=["tip"], show_labels=True, colors=[COLORS["tip"]],
                                                          radii=[1.8 * r]), static=True)
        if self.case is not None and self.case.gauges:
            rec.log("world/gauges", rr.Points3D.from_fields(labels=[g.name for g in self.case.gauges],
                                                            show_labels=True, colors=[COLORS["gauge"]],
                                                            radii=[2.0 * r]), static=True)
        for a in "xyz":
            rec.log(f"plots/tip/{a}", rr.SeriesLines(colors=[COLORS[a]], names=[f"tip {a} [m]"]), static=True)
        for i, g in enumerate(self.gauge_names):
            rec.log(f"plots/gauges/{g}", rr.SeriesLines(colors=[SERIES[i % len(SERIES)]], names=[f"{g} [µε]"]),
                    static=True)
        for i, s in enumerate(self.surface_names):
            rec.log(f"plots/surfaces/{s}", rr.SeriesLines(colors=[SERIES[i % len(SERIES)]], names=[f"{s} [deg]"]),
                    static=True)
        for m in self.aero_members:
            for i, where in enumerate(("root", "mid", "tip")):
                rec.log(f"plots/inflow/{m}/{where}", rr.SeriesLines(colors=[SERIES[i]], names=[f"λ0 {where} [m/s]"]),
                        static=True)

    def log_beam(self, rec: rr.RecordingStream, t: np.ndarray, positions: np.ndarray, quats: np.ndarray,
                 strain: np.ndarray | None = None, deflections: dict | None = None,
                 body: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """Samples (T,) of the beam: segments coloured by strain, nodes, tip, gauges, wing outline, flaps
        (deflections: name -> (T,) rad held at these times), and the tip displacement series (body:
        positions (T, 3) and quaternions (T, 4) of the body frame at these times, None = fixed)."""
        t = np.asarray(t, float)
        T = len(t)
        if T == 0:
            return
        a, b = self._segment_nodes()
        S = len(a)
        seg = np.stack([positions[:, a], positions[:, b]], axis=2)  # (T, S, 2, 3)
        if strain is not None and strain.shape[1] >= 4:
            comp = strain[:, br.STRAINS.index(self.strain)::4]
            if self.strain_limit <= 0 or np.abs(comp).max() > self.strain_limit:
                # live: the scale only grows, so earlier frames keep a consistent meaning
                self.strain_limit = max(self.strain_limit, _nice_limit(np.abs(comp).max()))
            colors = strain_colors(comp[:, self._segment_elements()], self.strain_limit)
        else:
            colors = np.broadcast_to(np.array([*COLORS["node"], 255], np.uint8), (T, S, 4))
        r = self.radius
        rec.send_columns("world/beam", indexes=_time(t), columns=rr.LineStrips3D.columns(
            strips=seg.reshape(T * S, 2, 3), colors=colors.reshape(T * S, 4), radii=np.full(T * S, r, np.float32)
        ).partition(lengths=np.full(T, S)))
        N = positions.shape[1]
        rec.send_columns("world/beam/nodes", indexes=_time(t), columns=rr.Points3D.columns(
            positions=positions.reshape(T * N, 3)).partition(lengths=np.full(T, N)))
        tip = positions[:, self.tip_node]
        rec.send_columns("world/beam/tip", indexes=_time(t), columns=rr.Points3D.columns(positions=tip))
        P, R = (np.zeros((T, 3)), np.broadcast_to(np.eye(3), (T, 3, 3))) if body is None else \
            (body[0], br.quat_matrix(body[1]))
        disp = tip - (P + R @ self.tip_reference)
        for k, ax in enumerate("xyz"):
            rec.send_columns(f"plots/tip/{ax}", indexes=_time(t), columns=rr.Scalars.columns(scalars=disp[:, k]))
        run = _Shape(self, positions, quats)
        self._log_gauge_points(rec, t, run)
        self._log_wing(rec, t, run, deflections or {})

    def _log_gauge_points(self, rec, t, run: "_Shape") -> None:
        case = self.case
        if case is None or not case.gauges:
            return
        pts = []
        for g in case.gauges:
            p, _, wy, wz = run.at(g.member, g.s)
            pts.append(p[:, 0] + g.y * wy[:, 0] + g.z * wz[:, 0])
        pts = np.stack(pts, axis=1)  # (T, G, 3)
        G = pts.shape[1]
        rec.send_columns("world/gauges", indexes=_time(t), columns=rr.Points3D.columns(
            positions=pts.reshape(-1, 3)).partition(lengths=np.full(len(t), G)))

    def _log_wing(self, rec, t, run: "_Shape", deflections: dict) -> None:
        case = self.case
        if case is None or case.aero is None:
            return
        T = len(t)
        outlines = []
        for mi in case.aero.members:
            c, a = case.aero.chord_of(mi), case.aero.reference_axis_of(mi)  # the member's planform
            off, n = self.offsets[mi], self.member_node_counts[mi]
            p = run.positions[:, off:off + n]
            _, wy, _ = br.section_axes(run.quats[:, off:off + n])
            le, te = p + a * c * wy, p - (1 - a) * c * wy
            outlines.append(np.concatenate([le, te[:, ::-1], le[:, :1]], axis=1))  # closed outline
        # one outline per lifting member at each sample (an aircraft's members have their own node counts)
        M = len(outlines)
        strips = [o[k] for k in range(T) for o in outlines]
        rec.send_columns("world/wing", indexes=_time(t), columns=rr.LineStrips3D.columns(
            strips=strips, colors=np.tile(np.array([*COLORS["wing"], 255], np.uint8), (T * M, 1)),
            radii=np.full(T * M, 0.002 * self.span, np.float32),
        ).partition(lengths=np.full(T, M)))
        for cs in case.aero.control_surfaces:
            c, a = case.aero.chord_of(cs.member), case.aero.reference_axis_of(cs.member)
            off = self.offsets[cs.member]
            s_nodes = self.node_s[off:off + self.member_node_counts[cs.member]]
            s = np.unique(np.concatenate([[cs.s_start, cs.s_end],
                                          s_nodes[(s_nodes > cs.s_start) & (s_nodes < cs.s_end)]]))
            p, _, wy, wz = run.at(cs.member, s)
            d = np.asarray(deflections.get(cs.name, np.full(T, cs.deflection)), float)[:, None, None]
            hinge = p - (cs.hinge - a) * c * wy
            flap = (1 - cs.hinge) * c
            te = hinge - flap * (np.cos(d) * wy + np.sin(d) * wz)  # trailing edge down for delta > 0
            outline = np.concatenate([hinge, te[:, ::-1], hinge[:, :1]], axis=1)
            rec.send_columns(f"world/surfaces/{cs.name}", indexes=_time(t), columns=rr.LineStrips3D.columns(
                strips=outline, colors=np.tile(np.array([*COLORS["surface"], 255], np.uint8), (T, 1)),
                radii=np.full(T, 0.004 * self.span, np.float32)))

    def log_body(self, rec, t, position, quat) -> None:
        """The body frame and its path (samples in time order, live or the whole run at once)."""
        position = np.asarray(position, float)
        rec.send_columns("world/body", indexes=_time(t), columns=rr.Transform3D.columns(
            translation=position, quaternion=np.asarray(quat, float)))
        paths = []
        for tk, p in zip(np.asarray(t, float), position):
            self.trail.add(float(tk), p)
            paths.append(self.trail.points())
        n = len(paths)
        rec.send_columns("world/path", indexes=_time(t), columns=rr.LineStrips3D.columns(
            strips=paths, colors=np.tile(np.array([*COLORS["path"], 255], np.uint8), (n, 1)),
            radii=np.full(n, 0.003 * self.span, np.float32)))

    def log_gauges(self, rec, t, names, strain) -> None:
        """Gauge readings (T, G), strain -> microstrain series."""
        for k, g in enumerate(names):
            rec.send_columns(f"plots/gauges/{g}", indexes=_time(t),
                             columns=rr.Scalars.columns(scalars=1e6 * np.asarray(strain)[:, k]))

    def log_surfaces(self, rec, t, names, deflection) -> None:
        for k, s in enumerate(names):
            rec.send_columns(f"plots/surfaces/{s}", indexes=_time(t),
                             columns=rr.Scalars.columns(scalars=np.degrees(np.asarray(deflection)[:, k])))

    def log_aero(self, rec, t, member: str, s, inflow0, alpha, lift, positions, quats) -> None:
        """One lifting member: lambda_0 series at root/mid/tip strips, lift arrows at the strips, using
        the beam shape (positions, quats: (T, N, ...)) at the same times."""
        n = inflow0.shape[1]
        if n:
            for where, k in (("root", 0), ("mid", n // 2), ("tip", n - 1)):
                rec.send_columns(f"plots/inflow/{member}/{where}", indexes=_time(t),
                                 columns=rr.Scalars.columns(scalars=inflow0[:, k]))
        if member not in self.member_names or n == 0:
            return
        if self.lift_scale <= 0:
            peak = np.abs(lift).max()
            if peak <= 0:
                return
            self.lift_scale = 0.12 * self.span / peak
        p, _, wy, wz = _Shape(self, positions, quats).at(self.member_names.index(member), s)
        al = np.asarray(alpha)[:, :, None]
        vec = self.lift_scale * np.asarray(lift)[:, :, None] * (np.cos(al) * wz + np.sin(al) * wy)
        T = len(t)
        rec.send_columns("world/aero/lift", indexes=_time(t), columns=rr.Arrows3D.columns(
            origins=p.reshape(-1, 3), vectors=vec.reshape(-1, 3),
            colors=np.tile(np.array([*COLORS["lift"], 255], np.uint8), (T * n, 1)),
            radii=np.full(T * n, 0.003 * self.span, np.float32)).partition(lengths=np.full(T, n)))

    def log_loads(self, rec, t, positions, quats, sets: list) -> None:
        """loads/external arrows at the beam times t; sets[k]: the LoadSet in force at t[k] (or None)."""
        shape = _Shape(self, positions, quats)
        origins, vectors, lengths = [], [], []
        stations = self.stations()
        for k, ls in enumerate(sets):
            cnt = 0
            for ld in (ls.loads if ls is not None else ()):
                where = self.station(ld, stations)
                if where is None:
                    continue
                p, wx, wy, wz = shape.at(where[0], where[1])
                f = ld["force"]
                if ld["follower"]:
                    f = f[0] * wx[k, 0] + f[1] * wy[k, 0] + f[2] * wz[k, 0]
                if self.load_scale <= 0 and np.linalg.norm(f) > 0:
                    self.load_scale = 0.25 * self.span / np.linalg.norm(f)
                origins.append(p[k, 0])
                vectors.append(self.load_scale * np.asarray(f, float))
                cnt += 1
            lengths.append(cnt)
        if not origins:
            origins, vectors = np.zeros((0, 3)), np.zeros((0, 3))
        rec.send_columns("world/loads", indexes=_time(t), columns=rr.Arrows3D.columns(
            origins=np.asarray(origins).reshape(-1, 3), vectors=np.asarray(vectors).reshape(-1, 3),
            colors=np.tile(np.array([*COLORS["load"], 255], np.uint8), (len(origins), 1)),
        ).partition(lengths=np.asarray(lengths)))

    def stations(self) -> dict:
        """Named stations as the solver node knows them: <member>/tip, <member>/root (tip/root for one
        member) and the case's point loads."""
        out = {}
        for i, (m, off, n) in enumerate(zip(self.member_names, self.offsets, self.member_node_counts)):
            length = float(self.node_s[off + n - 1])
            out[f"{m}/tip"], out[f"{m}/root"] = (i, length), (i, 0.0)
            if len(self.member_names) == 1:
                out["tip"], out["root"] = (i, length), (i, 0.0)
        if self.case is not None:
            for pl in self.case.point_loads:
                out[pl.name] = (pl.member, pl.s)
        return out

    def station(self, ld: dict, stations: dict):
        if ld["station"]:
            return stations.get(ld["station"])
        if ld["member"]:
            return (self.member_names.index(ld["member"]), ld["s"]) if ld["member"] in self.member_names else None
        return (0, ld["s"]) if len(self.member_names) == 1 else None

    # ---------------------------------------------------------------- layout

    def blueprint(self, panels: bool = True, play_state: str | None = None) -> rrb.Blueprint:
        """3-D view of the world on the left; tip, gauges, surfaces and inflow plots stacked on the right.
        panels=False hides the side and time panels (screenshots); play_state "following" keeps the time
        cursor on the latest sample (live view, a picture of the end of a run)."""
        plots = [rrb.TimeSeriesView(origin="plots/tip", name=f"tip displacement [m] (from {self.tip_reference_name})")]
        if self.gauge_names:
            plots.append(rrb.TimeSeriesView(origin="plots/gauges", name="strain gauges [µε]"))
        if self.surface_names:
            plots.append(rrb.TimeSeriesView(origin="plots/surfaces", name="control-surface deflections [deg]"))
        if self.aero_members:
            plots.append(rrb.TimeSeriesView(origin="plots/inflow", name="inflow λ0 [m/s]"))
        return rrb.Blueprint(
            rrb.Horizontal(rrb.Spatial3DView(origin="world", name=self.legend, eye_controls=None if self.eye is None
                                             else rrb.EyeControls3D(position=self.eye[0], look_target=self.eye[1])),
                           rrb.Vertical(*plots),
                           column_shares=[3, 2]),
            rrb.TimePanel(timeline=TIMELINE, play_state=play_state, state=None if panels else "hidden"),
            *([] if panels else [rrb.TopPanel(state="hidden")]), collapse_panels=not panels)


class _Shape:
    """The beam at T samples, for points along members."""

    def __init__(self, scene: Scene, positions, quats):
        self.scene, self.positions, self.quats = scene, positions, quats

    @property
    def member_offsets(self):
        return self.scene.offsets

    @property
    def member_node_counts(self):
        return self.scene.member_node_counts

    def at(self, member: int, s):
        return br.point_on_member(self, self.scene.node_s, member, s)


def camera_for(positions: np.ndarray) -> tuple:
    """A camera ahead of the beam, to its side and above, looking at the middle of the swept volume."""
    lo, hi = positions.reshape(-1, 3).min(axis=0), positions.reshape(-1, 3).max(axis=0)
    target = 0.5 * (lo + hi)
    size = max(float(np.linalg.norm(hi - lo)), 1e-3)
    # from the front (x forward), off to the side of the beam's mean direction, and from above
    side = np.sign(target[1]) if abs(target[1]) > 1e-9 else 1.0
    return tuple(target + size * np.array([0.9, -0.3 * side, 0.5])), tuple(target)


def _nice_limit(x: float) -> float:
    """A colour-scale limit >= x, rounded up to two significant digits."""
    if not np.isfinite(x) or x <= 0:
        return 1.0
    e = 10.0 ** (np.floor(np.log10(x)) - 1)
    return float(np.ceil(x / e * (1 - 1e-12)) * e)


def convert(run: br.BeamRun, rec: rr.RecordingStream, scene: Scene | None = None) -> Scene:
    """Log a whole run into `rec` (its sinks set by the caller) with `scene` (default: from the run)."""
    sc = scene or Scene.from_run(run)
    sc.log_static(rec)
    t = run.t
    body = None
    if run.body is not None and len(run.body.t):
        body = (_held(run.body.t, run.body.position, t), _held(run.body.t, run.body.quat, t))
        sc.log_body(rec, run.body.t, run.body.position, run.body.quat)
    defl = {}
    if run.surfaces is not None:
        sc.log_surfaces(rec, run.surfaces.t, run.surfaces.names, run.surfaces.deflection)
        held = _held(run.surfaces.t, run.surfaces.deflection, t)
        before = t < run.surfaces.t[0] - 1e-12  # no command yet: the case's default deflection
        defl = {n: np.where(before, np.nan, held[:, k]) for k, n in enumerate(run.surfaces.names)}
        if sc.case is not None and sc.case.aero is not None:
            defl = sc.surface_deflections(defl)
    sc.log_beam(rec, t, run.positions, run.quats, run.strain, defl, body)
    if run.gauges is not None:
        sc.log_gauges(rec, run.gauges.t, run.gauges.names, run.gauges.strain)
    for m, a in run.aero.items():
        k = np.clip(np.searchsorted(t, a.t - 1e-9), 0, len(t) - 1)  # the beam sample of each aero sample
        sc.log_aero(rec, a.t, m, a.s, a.inflow0, a.alpha, a.lift, run.positions[k], run.quats[k])
    if run.loads:
        starts = np.array([ls.t for ls in run.loads])
        idx = np.searchsorted(starts, t + 1e-12) - 1
        sc.log_loads(rec, t, run.positions, run.quats, [run.loads[i] if i >= 0 else None for i in idx])
    return sc


def recording(recording_id: str | None = None) -> rr.RecordingStream:
    return rr.RecordingStream(APP_ID, recording_id=recording_id, send_properties=False)


def save_rrd(run: br.BeamRun, path, strain: str = STRAIN_DEFAULT, panels: bool = True,
             play_state: str | None = None) -> Scene:
    """Convert a run into an .rrd file with its default blueprint."""
    path = Path(path)
    sc = Scene.from_run(run, strain)
    rec = recording()
    rec.save(str(path), default_blueprint=sc.blueprint(panels, play_state))
    convert(run, rec, sc)
    rec.flush()
    rec.disconnect()
    return sc


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def screenshot(rrd, png, size: tuple[int, int] = (1280, 800), time_s: float | None = None,
               timeout: float = 120.0, env: dict | None = None) -> Path:
    """A PNG of the viewer showing `rrd`, rendered headless (lavapipe): the viewer binary with
    --headless, driven over its API (rerun.experimental.ViewerClient) so that the picture is taken
    only once the file has loaded (`rerun FILE --screenshot-to` does not wait for that), with the
    time cursor at `time_s` (None: as the blueprint says)."""
    import time

    from rerun.experimental import ViewerClient

    port = _free_port()
    env = dict(os.environ if env is None else env)
    env.setdefault("RUST_LOG", "error")  # warnings would show as toasts over the picture
    proc = start_viewer(["--headless", "--window-size", f"{size[0]}x{size[1]}", "--port", port,
                         "--hide-welcome-screen"], port, env=env)
    deadline = time.monotonic() + timeout
    try:
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        client.open(str(Path(rrd).resolve()))
        while True:
            st = client.get_state()
            if not st.loading and st.recordings:
                break
            if time.monotonic() > deadline:
                raise TimeoutError(f"{rrd} did not finish loading in the viewer within {timeout:g} s")
            time.sleep(0.2)
        if time_s is not None:
            client.set_time(TIMELINE, duration=float(time_s), play_state="paused")
        time.sleep(1.0)  # a few frames for the views to lay out at the new time
        Path(png).parent.mkdir(parents=True, exist_ok=True)
        client.save_screenshot(str(png))
        return Path(png)
    finally:
        stop_viewer(proc)


class ViewerError(RuntimeError):
    """The viewer binary could not be started (no display, port taken, ...)."""


def port_open(port: int) -> bool:
    import socket

    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _die_with_parent() -> None:
    """preexec_fn: SIGTERM this child when the process that started it dies (Linux prctl), so a viewer
    serving for us is not left behind even if we are killed with SIGKILL."""
    import ctypes
    import signal

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def start_viewer(args: list, port: int, timeout: float = 20.0, env: dict | None = None, outlive: bool = False):
    """Start the viewer binary with `args` in its own session and wait until it listens on `port`; its
    log goes to a file in the temp folder.  outlive=False: it is stopped when this process dies (a
    server or a headless renderer of ours); True: it stays (a viewer window for the user).  Raises
    ViewerError with the viewer's own last error line if it exits first; the viewer is stopped if
    the wait fails or is interrupted."""
    import subprocess
    import tempfile
    import time

    env = dict(os.environ if env is None else env)
    env.setdefault("RUST_LOG", "warn")
    log = Path(tempfile.gettempdir()) / f"strainbeam_rerun_{os.getpid()}_{port}.log"
    with open(log, "wb") as f:
        proc = subprocess.Popen([viewer_binary(), *map(str, args)], env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=f, preexec_fn=None if outlive else _die_with_parent)
    try:
        t_end = time.monotonic() + timeout
        while not port_open(port):
            if proc.poll() is not None:
                lines = [ln for ln in log.read_text(errors="replace").splitlines() if "rror" in ln]
                why = lines[-1].strip() if lines else f"exit code {proc.returncode}"
                raise ViewerError(f"the rerun viewer stopped: {why[-300:]}")
            if time.monotonic() > t_end:
                raise ViewerError(f"the rerun viewer did not open port {port} within {timeout:g} s")
            time.sleep(0.1)
    except BaseException:  # also KeyboardInterrupt: never leave a half-started viewer behind
        stop_viewer(proc)
        raise
    return proc


def stop_viewer(proc) -> None:
    """Stop a viewer started by start_viewer (its whole process group)."""
    import signal
    import subprocess

    if proc is None or proc.poll() is not None:
        return
    os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
