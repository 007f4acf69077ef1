"""Live rerun view of a running graph: the entities of `strainbeam view`, streamed as they are published.

Subscribes (relative names, so namespaces and remapping work): beam/state (BeamState; beam/poses
only when no BeamState comes), body/odom, strain_gauges, aero/state, control_surfaces/command,
loads/external.  Samples are buffered and sent `flush_rate` times per wall second with
io/rerun_view.Scene, the code `strainbeam view` uses, on the `sim_time` timeline (header stamps).

    python -m strainbeam_ros.ros.rerun_bridge --ros-args -p case:=hale_wing_aero -p serve_web:=true

Where the data goes (PARAMETERS, any combination): `spawn` a native viewer (the default; without
a display the bridge serves the web viewer instead), `serve_web` on 127.0.0.1 (web_port, grpc_port),
`connect` to a running viewer's gRPC URL, `save` an .rrd file (finalized on SIGINT/SIGTERM).
"""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import rclpy
import rerun as rr
from geometry_msgs.msg import PoseArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import JointState
from strainbeam_msgs.msg import AeroState, BeamState, ExternalLoadArray, StrainGaugeArray

from ..config import ConfigError, load_case, resolve_case_path
from ..io import beam_run as br
from ..io import rerun_view as rv

# every parameter with its default, in one place
PARAMETERS = {
    "case": "",  # the run's case (gauge points, wing outline, flaps, undeformed tip); '' = messages only
    "overrides": [""],  # --set style overrides of the case
    "spawn": True,  # start a native viewer (or connect to the one on viewer_port); no display: serve_web
    "viewer_port": 9876,  # gRPC port of the native viewer
    "serve_web": False,  # serve the web viewer on 127.0.0.1
    "web_port": 9090,  # HTTP port of the web viewer
    "grpc_port": 9877,  # gRPC port the web viewer reads from
    "connect": "",  # gRPC URL of a running viewer or server, e.g. rerun+http://127.0.0.1:9876/proxy
    "save": "",  # also write this .rrd file
    "strain": rv.STRAIN_DEFAULT,  # strain colouring the beam: eps_x, kappa_x, kappa_y, kappa_z
    "strain_limit": 0.0,  # colour scale +-limit; 0: grows with the largest strain seen
    "flush_rate": 20.0,  # Hz of wall time at which buffered samples are sent
    "queue_depth": 1000,  # subscription queue: a fast solver must not drop samples between flushes
}


POSES_GRACE_S = 1.0  # wall s that beam/poses waits for a beam/state before it draws the beam alone


class BridgeError(RuntimeError):
    """A parameter combination the bridge cannot serve."""


class RerunBridge(Node):
    def __init__(self, context=None, **overrides):
        super().__init__("strainbeam_rerun_bridge", context=context)
        for name, default in PARAMETERS.items():
            self.declare_parameter(name, overrides.get(name, default))
        p = {name: self.get_parameter(name).value for name in PARAMETERS}
        self.p = p
        if p["strain"] not in br.STRAINS:
            raise BridgeError(f"parameter strain: one of {', '.join(br.STRAINS)}, got {p['strain']!r}")
        ov = [o for o in p["overrides"] if o]
        self.case = load_case(resolve_case_path(p["case"]), ov) if p["case"] else None
        # the case's geometry now, not in the first flush: the kinematics' machine code takes ~1 s to load, and
        # the samples waited behind it (a run that ended meanwhile lost its last ones when the bridge stopped)
        self.case_positions = br.undeformed_positions(self.case) if self.case is not None else None
        self.children: list[subprocess.Popen] = []  # viewers this node started and stops (web server)
        self.rec = rv.recording()
        self.sinks_info = self._sinks()
        self.scene: rv.Scene | None = None
        self.static_sent = False
        self.have_state = False
        self.beam_rows: list[dict] = []
        self.pose_rows: list[dict] = []
        self.odom_rows: list[dict] = []
        self.gauge_rows: list[dict] = []
        self.aero_rows: dict[str, list] = {}
        self.command_rows: list[dict] = []
        self.last_odom: dict | None = None
        self.last_deflection: dict[str, float] = {}
        self.loads: br.LoadSet | None = None
        self.first_pose_wall = 0.0
        self._last_beam: dict | None = None  # the latest beam sample sent (aero arrows hang on its shape)
        self.samples = 0
        self.taken = 0  # messages handled, of every topic (stopping.drain at a stop)
        q = int(p["queue_depth"])
        for msg_type, topic, on in ((BeamState, "beam/state", self._on_state), (PoseArray, "beam/poses", self._on_poses),
                                    (Odometry, "body/odom", self._on_odom),
                                    (StrainGaugeArray, "strain_gauges", self._on_gauges),
                                    (AeroState, "aero/state", self._on_aero),
                                    (JointState, "control_surfaces/command", self._on_command),
                                    (ExternalLoadArray, "loads/external", self._on_loads)):
            self.create_subscription(msg_type, topic, self._counted(on), q)
        self.create_timer(1.0 / max(float(p["flush_rate"]), 0.1), self.flush)

    def _counted(self, on):
        def take(msg):
            self.taken += 1
            on(msg)
        return take

    # ------------------------------------------------------------- where the data goes

    def _sinks(self) -> list[str]:
        p = self.p
        sinks, info = [], []
        spawn, web = bool(p["spawn"]), bool(p["serve_web"])
        if spawn and not rv.has_display():
            self.get_logger().warn("no display for a native viewer: serving the web viewer instead")
            spawn, web = False, True
        if p["save"]:
            sinks.append(rr.FileSink(str(p["save"])))
            info.append(f"file {p['save']}")
        if p["connect"]:
            sinks.append(rr.GrpcSink(str(p["connect"])))
            info.append(f"viewer {p['connect']}")
        try:
            if spawn:
                port = int(p["viewer_port"])
                if not rv.port_open(port):  # else: a viewer is already there, as rerun's own spawn() does
                    rv.start_viewer(["--port", port, "--expect-data-soon"], port, outlive=True)  # the user's window
                sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
                info.append(f"native viewer on port {port}")
            if web:
                g, w = int(p["grpc_port"]), int(p["web_port"])
                self.children.append(rv.start_viewer(["--serve-web", "--bind", "127.0.0.1", "--port", g,
                                                      "--web-viewer-port", w], g))
        except rv.ViewerError as e:
            raise BridgeError(str(e)) from None
        if web:
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{g}/proxy"))
            info.append(f"web viewer http://127.0.0.1:{w}/?url=rerun%2Bhttp://127.0.0.1:{g}/proxy")
        if not sinks:
            raise BridgeError("nothing to stream to: set spawn, serve_web, connect or save")
        self.rec.set_sinks(*sinks)
        return info

    # ------------------------------------------------------------- subscriptions

    def _row(self, d: dict) -> dict:
        d["body"] = self.last_odom
        d["deflections"] = dict(self.last_deflection)
        d["loads"] = self.loads
        return d

    def _on_state(self, msg):
        self.have_state = True
        self.beam_rows.append(self._row(br.beam_from_msg(msg)))

    def _on_poses(self, msg):
        if not self.have_state:  # beam/poses only stands in for a graph without beam/state
            if not self.pose_rows:
                self.first_pose_wall = time.monotonic()
            self.pose_rows.append(self._row(br.poses_from_msg(msg)))

    def _on_odom(self, msg):
        self.last_odom = br.odom_from_msg(msg)
        self.odom_rows.append(self.last_odom)

    def _on_gauges(self, msg):
        self.gauge_rows.append(br.gauges_from_msg(msg))

    def _on_aero(self, msg):
        d = br.aero_from_msg(msg)
        last = self.beam_rows[-1] if self.beam_rows else self._last_beam
        if last is not None:
            d["positions"], d["quats"] = last["positions"], last["quats"]
        self.aero_rows.setdefault(d["member"], []).append(d)

    def _on_command(self, msg):
        d = br.command_from_msg(msg)
        for n, v in zip(d["names"], d["deflection"]):
            self.last_deflection[n] = float(v)
        self.command_rows.append({"t": d["t"], "values": dict(self.last_deflection)})

    def _on_loads(self, msg):
        self.loads = br.loads_from_msg(msg)

    # ------------------------------------------------------------- sending

    def _make_scene(self, first: dict) -> rv.Scene:
        counts = first["member_node_counts"]
        offsets = [int(x) for x in np.concatenate([[0], np.cumsum(counts)[:-1]])]
        case = self.case
        if case is not None:
            if len(self.case_positions) != sum(counts):
                self.get_logger().warn(f"case {case.name} has another node count than beam/state: not used")
                case = None
        sc = rv.Scene.for_beam(first["member_names"], counts, br.arclength(first["positions"], offsets, counts, case),
                               case, self.p["strain"])
        sc.strain_limit = float(self.p["strain_limit"])
        # the case's node count matches (checked above): its undeformed tip, in the body frame
        ref = self.case_positions[sc.tip_node] if case is not None else None
        if ref is None:  # the first sample, in the body frame
            P, R = np.zeros(3), np.eye(3)
            if first["body"] is not None:
                P, R = first["body"]["position"], br.quat_matrix(first["body"]["quat"])
            ref = R.T @ (first["positions"][sc.tip_node] - P)
            sc.tip_reference_name = f"t = {first['t']:g} s"
        sc.tip_reference = ref
        sc.eye = rv.camera_for(first["positions"][None])
        return sc

    def flush(self) -> None:
        if not self.have_state and self.pose_rows and self.scene is None and \
                time.monotonic() - self.first_pose_wall < POSES_GRACE_S:
            return  # the solver publishes beam/poses just before beam/state: wait for the latter
        rows = self.beam_rows if self.have_state else self.pose_rows
        if self.have_state:
            self.pose_rows.clear()
        if self.scene is None:
            if not rows:
                return
            self.scene = self._make_scene(rows[0])
        sc, rec = self.scene, self.rec
        if not self.static_sent:
            sc.gauge_names = sc.gauge_names or (list(self.gauge_rows[0]["names"]) if self.gauge_rows else [])
            sc.aero_members = sc.aero_members or list(self.aero_rows)
            sc.surface_names = sc.surface_names or list(self.last_deflection)
            sc.log_static(rec)
            rec.send_blueprint(sc.blueprint(play_state="following"))
            self.static_sent = True
        rows = [r for r in rows if r["positions"].shape[0] == sum(sc.member_node_counts)]
        if rows:
            t = np.array([r["t"] for r in rows])
            pos = np.stack([r["positions"] for r in rows])
            quat = np.stack([r["quats"] for r in rows])
            strain = np.stack([r["strain"] for r in rows]) if rows[0]["strain"] is not None and \
                len({len(r["strain"]) for r in rows}) == 1 else None
            body = None
            if any(r["body"] is not None for r in rows):
                body = (np.stack([r["body"]["position"] if r["body"] else np.zeros(3) for r in rows]),
                        np.stack([r["body"]["quat"] if r["body"] else np.array([0, 0, 0, 1.0]) for r in rows]))
            defl = {}
            if self.case is not None and self.case.aero is not None:
                named = {n for r in rows for n in r["deflections"]}
                defl = sc.surface_deflections({n: np.array([r["deflections"].get(n, np.nan) for r in rows])
                                               for n in named})
            sc.log_beam(rec, t, pos, quat, strain, defl, body)
            if any(r["loads"] is not None for r in rows):
                sc.log_loads(rec, t, pos, quat, [r["loads"] for r in rows])
            self._last_beam = rows[-1]
            self.samples += len(rows)
        self.beam_rows.clear()
        self.pose_rows.clear()
        if self.odom_rows:
            o = self.odom_rows
            sc.log_body(rec, [r["t"] for r in o], np.stack([r["position"] for r in o]), np.stack([r["quat"] for r in o]))
            o.clear()
        if self.gauge_rows:
            g = [r for r in self.gauge_rows if len(r["strain"]) == len(self.gauge_rows[0]["strain"])]
            sc.log_gauges(rec, [r["t"] for r in g], g[0]["names"], np.stack([r["strain"] for r in g]))
            self.gauge_rows.clear()
        for m, rows_a in self.aero_rows.items():
            ok = [r for r in rows_a if "positions" in r and len(r["lift"]) == len(rows_a[0]["lift"])]
            if ok:
                n, k = len(ok[0]["lift"]), max(ok[0]["states_per_strip"], 1)
                inflow0 = np.stack([r["inflow"].reshape(n, k)[:, 0] if r["states_per_strip"] else np.zeros(n)
                                    for r in ok])
                sc.log_aero(rec, [r["t"] for r in ok], m, ok[0]["s"], inflow0, np.stack([r["alpha"] for r in ok]),
                            np.stack([r["lift"] for r in ok]), np.stack([r["positions"] for r in ok]),
                            np.stack([r["quats"] for r in ok]))
            rows_a.clear()
        if self.command_rows:
            names = sorted({n for r in self.command_rows for n in r["values"]})
            new = [n for n in names if n not in sc.surface_names]
            if new:
                sc.surface_names += new
                sc.log_static(rec)
            sc.log_surfaces(rec, [r["t"] for r in self.command_rows], names,
                            np.array([[r["values"].get(n, 0.0) for n in names] for r in self.command_rows]))
            self.command_rows.clear()

    def close(self) -> None:
        """Send what is buffered and finalize the recording (the .rrd footer)."""
        self.flush()
        self.rec.flush()
        self.rec.disconnect()
        for proc in self.children:
            rv.stop_viewer(proc)


def main(args=None) -> int:
    from rclpy.signals import SignalHandlerOptions

    from . import stopping

    # a signal ends the node between two instructions with the context still valid (ros/stopping.py)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stopping.install()
    node = None
    try:
        node = RerunBridge()
        node.get_logger().info("streaming to " + "; ".join(node.sinks_info))
        print("rerun bridge: streaming to " + "; ".join(node.sinks_info), flush=True)
        stopping.spin(node)
        return 0
    except stopping.StopRequested as e:
        # what reached the bridge before the signal goes into the recording: a run that just ended has its
        # last samples still queued here
        stopping.ignore()
        if node is not None:
            stopping.drain(node, lambda: node.taken)
        return e.code
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        return 0
    except (BridgeError, ConfigError) as e:
        print(f"rerun_bridge: error: {' '.join(str(e).split())}", file=sys.stderr, flush=True)
        return 2
    finally:
        stopping.ignore()
        if node is not None:
            node.close()
            print(f"rerun bridge: {node.samples} beam samples sent", flush=True)
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
