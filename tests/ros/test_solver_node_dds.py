"""The solver node in its own process over real DDS: every step's poses arrive with the core's values."""
import os
import subprocess
import sys

import numpy as np

from graph_helpers import domain as graph_domain, spin_until_exit
from ros_required import require_ros

rclpy = require_ros()
from geometry_msgs.msg import PoseArray  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from strainbeam_ros.config import load_case, resolve_case_path  # noqa: E402
from strainbeam_ros.core import solvers  # noqa: E402
from strainbeam_ros.ros import frames  # noqa: E402


def _spawn(domain, *params):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_PYTHON_CHECK_FIELDS="1")
    args = [sys.executable, "-m", "strainbeam_ros.ros.solver_node", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_every_step_arrives_with_the_core_values():
    domain = graph_domain()
    steps = 20
    proc = _spawn(domain, "case:=cantilever_1m", f"duration:={steps * 1e-3}", "wait_for_subscribers:=1")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("probe", context=ctx)
        got, clocks = [], []
        node.create_subscription(PoseArray, "beam/poses", got.append, 100)
        node.create_subscription(Clock, "/clock", clocks.append, 100)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        spin_until_exit(ex, proc)
    finally:
        rclpy.shutdown(context=ctx)
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in got]
    # the start state (published once a subscriber is there) and every step after it
    assert stamps[-(steps + 1):] == [k * 1_000_000 for k in range(steps + 1)]
    assert all(m.header.frame_id == "world" for m in got)
    # an independent value: the start state is the undeformed 1 m cantilever along the right wing,
    # REP-103 -y, every node frame aligned with the world's (20 elements, 41 nodes)
    start = got[-(steps + 1)]
    np.testing.assert_allclose([[p.position.x, p.position.y, p.position.z] for p in start.poses],
                               [[0.0, -k / 40, 0.0] for k in range(41)], atol=1e-12)
    assert all((p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) == (0.0, 0.0, 0.0, 1.0)
               for p in start.poses)
    # the same numbers as the core, converted to REP-103
    case = load_case(resolve_case_path("cantilever_1m"))
    system, _, _ = solvers.build_system(case)
    r = solvers.simulate(case, system, duration=steps * 1e-3)
    last = np.array([[p.position.x, p.position.y, p.position.z] for p in got[-1].poses])
    np.testing.assert_allclose(last, frames.vector_to_ros(r.nodes[-1]), atol=1e-12)
    assert len(clocks) >= steps


def test_a_ros_parameter_file_overrides_the_defaults(tmp_path):
    # ROS users configure nodes with --params-file; the node declares every parameter, so it just works
    params = tmp_path / "solver.yaml"
    params.write_text("strainbeam_solver:\n  ros__parameters:\n    case: cantilever_1m\n    duration: 0.003\n"
                      "    overrides: ['structure.elements=4']\n    wait_for_subscribers: 1\n")
    domain = graph_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([sys.executable, "-m", "strainbeam_ros.ros.solver_node", "--ros-args", "--params-file",
                             str(params)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("probe", context=ctx)
        got = []
        node.create_subscription(PoseArray, "beam/poses", got.append, 100)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        spin_until_exit(ex, proc)
    finally:
        rclpy.shutdown(context=ctx)
    assert got and all(len(m.poses) == 2 * 4 + 1 for m in got)  # 4 elements -> 9 nodes
    assert got[-1].header.stamp.nanosec == 3_000_000
