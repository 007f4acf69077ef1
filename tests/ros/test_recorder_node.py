"""The recorder node over real DDS, next to the solver node (each in its own process): a stop by signal
finalizes the bag with every step's messages at log time = stamp; after SIGKILL the bag is repaired
losing less than max_chunk_duration of sim time; a write error ends the node non-zero."""
import os
import resource
import signal
import subprocess
import sys
import time
from contextlib import contextmanager

import pytest

from graph_helpers import domain as graph_domain
from ros_required import require_ros

rclpy = require_ros()
import rclpy.executors  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from strainbeam_ros.io import bag  # noqa: E402
from strainbeam_ros.ros.messages import message_class  # noqa: E402

STEPS = 20
STEP_NS = 1_000_000
STEPPED = ["/beam/poses", "/beam/state", "/body/odom", "/clock"]  # published every step
TOPICS = STEPPED + ["/diagnostics"]


def _solver_topics():
    """Every topic the solver publishes for the case (wait_for_all_topics holds it until each is heard)."""
    from strainbeam_ros.config import load_case, resolve_case_path
    from strainbeam_ros.ros import outputs

    case = load_case(resolve_case_path("cantilever_1m"))
    return sorted({"/" + t.lstrip("/") for t in outputs.topic_types(case, False)} | set(TOPICS))


def _env(domain):
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_PYTHON_CHECK_FIELDS="1", OPENBLAS_NUM_THREADS="1")


def _node(module, domain, params, **kw):
    args = [sys.executable, "-m", f"strainbeam_ros.ros.{module}", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=_env(domain), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            **kw)


@contextmanager
def _probe(domain):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("probe", context=ctx)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        yield node, ex
    finally:
        rclpy.shutdown(context=ctx)


def _spin_until(ex, cond, timeout, what):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return
        ex.spin_once(timeout_sec=0.05)
    raise AssertionError(f"timed out waiting for {what}")


def _recorded_run(tmp_path, recorder_params, gate_topics=TOPICS):
    """Recorder + solver; the solver's first publish is held until every one of its topics has a
    subscriber on its own side (wait_for_all_topics: the recorder's, matched) and beam/poses has two
    (the recorder and the probe), so nothing is published before it can be recorded.
    Returns (recorder process, the poses the probe received)."""
    domain = graph_domain()
    rec = _node("recorder_node", domain, [f"output:={tmp_path / 'run'}"] + recorder_params)
    solver = _node("solver_node", domain, ["case:=cantilever_1m", f"duration:={STEPS * 1e-3}",
                                           "wait_for_subscribers:=2", "wait_for_all_topics:=true"])
    try:
        with _probe(domain) as (node, ex):
            def subscribed():
                return all(any(i.node_name == "strainbeam_recorder" for i in node.get_subscriptions_info_by_topic(t))
                           for t in gate_topics)

            _spin_until(ex, subscribed, 60, "the recorder's subscriptions")
            poses = []
            node.create_subscription(PoseArray, "beam/poses", poses.append, 100)  # the second subscriber: go
            # its start-up compiles the step kernels after a kernel edit (minutes on a loaded machine)
            _spin_until(ex, lambda: solver.poll() is not None, 600, "the solver to finish")
            assert solver.returncode == 0, solver.stdout.read()
            _spin_until(ex, lambda: len(poses) >= STEPS + 1, 60, "the probe's poses")
        return rec, poses
    except BaseException:
        for p in (rec, solver):
            if p.poll() is None:
                p.kill()
        raise


def _check_log_time_is_the_stamp(messages):
    for m in messages:
        if not bag.has_leading_stamp(m.type_name):
            continue  # (tf, markers) logged at the followed /clock
        msg = deserialize_message(m.data, message_class(m.type_name))
        st = msg.clock if m.topic == "/clock" else msg.header.stamp
        assert m.log_time_ns == st.sec * 1_000_000_000 + st.nanosec, m.topic


@pytest.mark.parametrize("sig, params", [(signal.SIGINT, ["topics:=[" + ",".join(_solver_topics()) + "]"]),
                                         (signal.SIGTERM, [])], ids=["sigint-selected", "sigterm-all"])
def test_a_signal_finalizes_the_bag_with_every_step_at_its_stamp(tmp_path, sig, params):
    rec, poses = _recorded_run(tmp_path, params)
    rec.send_signal(sig)  # what is still in flight is taken before the bag is closed (recorder_node._drain)
    out = rec.communicate(timeout=30)[0]
    assert rec.returncode == 0, out
    assert "finalized" in out

    info = bag.bag_info(tmp_path / "run")
    assert info.finalized and info.metadata_yaml
    topics = {t.topic: t for t in info.topics}
    assert set(TOPICS) <= set(topics)
    if not params:  # all topics, less the wall-clock ones
        assert "/rosout" not in topics and "/parameter_events" not in topics
    assert "reliability: reliable" in topics["/beam/poses"].offered_qos_profiles
    got = list(bag.read_messages(tmp_path / "run"))
    for topic in STEPPED:
        # the start state, then every step, in order
        times = [m.log_time_ns for m in got if m.topic == topic]
        assert sorted(set(times)) == [k * STEP_NS for k in range(STEPS + 1)] and times == sorted(times), topic
    assert any(m.topic == "/diagnostics" for m in got)
    _check_log_time_is_the_stamp(got)
    # the recorded bytes are the published bytes: all the probe got (it joined last) and in the same order
    recorded = [m.data for m in got if m.topic == "/beam/poses"]
    assert recorded[-len(poses):] == [serialize_message(p) for p in poses]


def test_after_sigkill_repair_loses_less_than_max_chunk_duration(tmp_path):
    bound_ns = 5 * STEP_NS
    rec, _ = _recorded_run(tmp_path, [f"max_chunk_duration:={bound_ns / 1e9}"])
    # kill once the recorder has had the last steps: every chunk but the open one, which spans less than
    # the bound, is then on disk (where chunks start depends on when /diagnostics arrives)
    last = STEPS * STEP_NS
    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and (bag.bag_info(tmp_path / "run").end_ns or 0) <= last - bound_ns:
        time.sleep(0.05)
    rec.kill()
    rec.wait(timeout=30)
    info = bag.bag_info(tmp_path / "run")
    assert not info.finalized and not info.metadata_yaml
    fixed = bag.repair(tmp_path / "run", tmp_path / "fixed")
    assert fixed.finalized
    got = list(bag.read_messages(tmp_path / "fixed"))
    _check_log_time_is_the_stamp(got)
    kept = max(m.log_time_ns for m in got)
    assert last - kept <= bound_ns  # lost: only the open chunk, which spans less than the bound
    for topic in STEPPED:
        times = [m.log_time_ns for m in got if m.topic == topic]
        # a prefix of the run, each topic up to the last finished chunk
        assert times == [k * STEP_NS for k in range(len(times))], topic
        assert last - times[-1] <= bound_ns, (topic, times)


def test_a_write_error_is_logged_and_the_node_exits_non_zero(tmp_path):
    # the kernel refuses to grow the file past 100 kB (EFBIG: the same path as a full disk); the run
    # writes megabytes
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, resource.RLIM_INFINITY))

    domain = graph_domain()
    rec = _node("recorder_node", domain, [f"output:={tmp_path / 'run'}", "compression:=none",
                                          "chunk_size:=4096"], preexec_fn=limit)
    solver = _node("solver_node", domain, ["case:=cantilever_1m", "duration:=0.5", "wait_for_subscribers:=1"])
    try:
        out = rec.communicate(timeout=60)[0]
    finally:
        for p in (rec, solver):
            if p.poll() is None:
                p.kill()
            p.wait(timeout=30)
    assert rec.returncode == 1, out
    assert "recording stopped: cannot write bag file" in out and "file too large" in out
    assert bag.bag_info(tmp_path / "run").message_count > 0  # what was written before is readable
