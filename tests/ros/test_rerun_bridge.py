"""The live rerun bridge in its own process over real DDS: a solver node's run arrives in the saved
.rrd with the entities of `strainbeam view`, every step on the sim_time timeline."""
import os
import signal
import subprocess
import sys
import time

import numpy as np

from graph_helpers import domain as graph_domain
from ros_required import require_ros

rclpy = require_ros()
import rclpy.executors  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from strainbeam_ros.io import rerun_view as rv  # noqa: E402

STEPS = 20


def _env(domain, tmp_path):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_PYTHON_CHECK_FIELDS="1", XDG_CONFIG_HOME=str(tmp_path / "xdg"), RUST_LOG="error")


def _node(module, env, *params):
    args = [sys.executable, "-m", module, "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _entities(path):
    from rerun.chunk import RrdReader

    out = {}
    for chunk in RrdReader(str(path)).store().stream():
        out.setdefault(str(chunk.entity_path), []).append(chunk.to_record_batch())
    return out


def _times(batches):
    secs = []
    for b in batches:
        for x in b.column("sim_time").to_pylist():
            secs.append(x.total_seconds() if hasattr(x, "total_seconds") else x * 1e-9)
    return np.array(secs)


def test_a_solver_run_streams_into_the_saved_recording(tmp_path):
    domain = graph_domain()
    env = _env(domain, tmp_path)
    out = tmp_path / "live.rrd"
    bridge = _node("strainbeam_ros.ros.rerun_bridge", env, f"save:={out}", "spawn:=false",
                   "case:=cantilever_1m", "overrides:=['structure.elements=4']")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        # the probe hears /clock only (the bridge does not subscribe it); the solver holds its first
        # publish until the bridge's beam/poses subscription and a subscriber of every other topic
        # (the bridge's beam/state and body/odom, the probe's /clock, tf and markers) are matched on its side
        probe = rclpy.create_node("probe", context=ctx)
        clocks = []
        probe.create_subscription(Clock, "/clock", clocks.append, 100)
        from strainbeam_ros.ros import messages, outputs

        for topic in ("tf", "tf_static", "beam/markers"):  # the viewer outputs the bridge does not take
            probe.create_subscription(messages.message_class(outputs.TOPIC_TYPES[topic]), topic, lambda m: None,
                                      outputs.publisher_qos(topic))
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        solver = _node("strainbeam_ros.ros.solver_node", env, "case:=cantilever_1m",
                       "overrides:=['structure.elements=4']", f"duration:={STEPS * 1e-3}", "wait_for_subscribers:=1",
                       "wait_for_all_topics:=true")
        t_end = time.monotonic() + 60
        while time.monotonic() < t_end and len(clocks) < STEPS + 1:
            ex.spin_once(timeout_sec=0.05)
        assert solver.wait(timeout=60) == 0, solver.stdout.read()
        assert len(clocks) == STEPS + 1, (len(clocks), solver.stdout.read())  # the last step reached this host
    finally:
        bridge.send_signal(signal.SIGINT)
        text = bridge.communicate(timeout=30)[0]
        rclpy.shutdown(context=ctx)
    assert bridge.returncode == 130, text  # stopped by SIGINT (ros/stopping.py)
    assert "streaming to file" in text and f"{STEPS + 1} beam samples sent" in text, text
    r = subprocess.run([rv.viewer_binary(), "rrd", "verify", str(out)], capture_output=True, text=True, env=env,
                       timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    ents = _entities(out)
    for e in ("/world", "/world/beam", "/world/beam/nodes", "/world/beam/tip", "/world/body", "/plots/tip/z"):
        assert e in ents, e
    # every step, at its sim time (s), as the view of a bag of the same run would have
    np.testing.assert_allclose(np.sort(_times(ents["/world/beam"])), np.arange(STEPS + 1) * 1e-3, atol=1e-9)
    strips = [s for b in ents["/world/beam"] for s in b.column(
        [n for n in b.schema.names if "strips" in n][0]).to_pylist()]
    assert all(len(s) == 8 for s in strips)  # 4 elements: 9 nodes, 8 segments
    tip = [v for b in ents["/plots/tip/z"] for n in b.schema.names if "scalars" in n
           for v in b.column(n).to_pylist()]
    assert len(tip) == STEPS + 1 and abs(tip[0][0]) < 1e-12  # from the undeformed tip, at rest at t = 0


def test_bad_parameters_are_one_line_exit_2(tmp_path):
    env = _env(graph_domain(), tmp_path)
    for params, why in ((["spawn:=false"], "nothing to stream to"),
                        (["spawn:=false", f"save:={tmp_path / 'x.rrd'}", "strain:=bogus"], "parameter strain"),
                        (["spawn:=false", f"save:={tmp_path / 'x.rrd'}", "case:=no_such_case"], "no_such_case")):
        p = _node("strainbeam_ros.ros.rerun_bridge", env, *params)
        text = p.communicate(timeout=30)[0]
        assert p.returncode == 2, text
        assert why in text and "Traceback" not in text, text


def test_beam_poses_stand_in_only_without_beam_state(tmp_path, monkeypatch):
    # in-process, callbacks called directly: the solver publishes beam/poses just before beam/state,
    # so a flush between the two must not draw the beam from the poses (another member layout)
    from geometry_msgs.msg import Pose, PoseArray
    from strainbeam_msgs.msg import BeamState
    from strainbeam_ros.ros import rerun_bridge as rb

    def poses(k):
        return PoseArray(poses=[Pose() for _ in range(5)])

    def state(k):
        m = BeamState(node_poses=[Pose() for _ in range(5)], member_names=["wing"], member_node_counts=[5],
                      strain=[0.0] * 8)
        m.header.stamp.nanosec = k * 1_000_000
        return m

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=graph_domain())
    try:
        node = rb.RerunBridge(context=ctx, save=str(tmp_path / "a.rrd"), spawn=False)
        node._on_poses(poses(0))
        node.flush()  # within the grace time: nothing drawn yet
        assert node.scene is None
        node._on_state(state(0))
        node._on_poses(poses(1))
        node._on_state(state(1))
        node.flush()
        assert node.scene.member_names == ["wing"] and node.samples == 2
        node.close()
        node.destroy_node()

        alone = rb.RerunBridge(context=ctx, save=str(tmp_path / "b.rrd"), spawn=False)
        monkeypatch.setattr(rb, "POSES_GRACE_S", 0.0)  # no beam/state in this graph
        alone._on_poses(poses(0))
        alone.flush()
        assert alone.scene.member_names == ["beam"] and alone.samples == 1
        alone.close()
        alone.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)

