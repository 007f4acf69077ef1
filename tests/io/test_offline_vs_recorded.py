"""An offline bag (`strainbeam simulate --out`, no graph) and a recorded lock-step launch (solver, aero
node and recorder over real DDS) hold the same thing as a ROS user sees it: every message readable by
rosbags' AnyReader with the types taken from the bag and by mcap_ros2; the same bytes on every data
topic (DDS pads a payload to a multiple of 4 bytes: so does the offline writer); the same offered QoS
per topic (aero/state transient-local from the aero node); /diagnostics in both, at the same log
times with the same status and the same solver figures.  Both carry the resolved case."""
import os
import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
import yaml

from ros_required import require_ros

rclpy = require_ros()
from rclpy.serialization import deserialize_message  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ros"))
from graph_helpers import domain as graph_domain, env as graph_env  # noqa: E402

from strainbeam_ros.io.bag import bag_info, read_messages  # noqa: E402
from strainbeam_ros.io.beam_run import bag_custom_data  # noqa: E402
from strainbeam_ros.io.case_data import case_from_meta, resolved_case_yaml  # noqa: E402

CASE = "hale_wing_aero"
STEPS = 12  # past step 10: the solver's periodic /diagnostics and the final one
DT = 0.01
CLI = [sys.executable, "-m", "strainbeam_ros.cli"]
# what only the node can know (wall clock of its own loop, DDS round trips, pacing): not compared
WALL_KEYS = {"real_time_factor", "pace", "wall_step_s", "wall_publish_s", "aero_exchanges", "aero_wait_s",
             "aero_startup_exchanges"}


def _launch_recorded(out: Path) -> None:
    from strainbeam_msgs.srv import StepN

    domain = graph_domain()
    env = graph_env(domain)
    proc = subprocess.Popen(CLI + ["launch", CASE, "--pace", "lockstep", "--duration", str(STEPS * DT),
                                   "--record", str(out)], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("stepper", context=ctx)
        client = node.create_client(StepN, "/strainbeam_solver/step_n")
        assert client.wait_for_service(timeout_sec=90), "solver service never appeared"
        fut = client.call_async(StepN.Request(steps=STEPS))
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.spin_until_future_complete(fut, timeout_sec=60)
        assert fut.result() is not None and fut.result().success
        text, _ = proc.communicate(timeout=240)
        assert proc.returncode == 0, text
    finally:
        if proc.poll() is None:  # the launcher stops its nodes on SIGINT
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
        rclpy.shutdown(context=ctx)
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bags")
    _launch_recorded(d / "launched")
    r = subprocess.run(CLI + ["simulate", CASE, "--duration", str(STEPS * DT), "--out", str(d / "offline")],
                       env=graph_env(graph_domain()), capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    return {"recorded": d / "launched", "offline": d / "offline" / "bag"}


def _by_topic(bag):
    out = {}
    for m in read_messages(bag):
        out.setdefault(m.topic, []).append(m)
    return out


def _rosbags_counts(bag: Path) -> Counter:
    """Every message deserialized by rosbags with the types from the bag's own schemas."""
    from rosbags.highlevel import AnyReader

    n = Counter()
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)  # raises on any size or layout mismatch
            n[conn.topic] += 1
    return n


def _mcap_ros2_counts(bag: Path) -> Counter:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    n = Counter()
    for f in sorted(bag.glob("*.mcap")):
        with open(f, "rb") as fh:
            for _, channel, _, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                assert msg is not None
                n[channel.topic] += 1
    return n


@pytest.mark.parametrize("which", ["offline", "recorded"])
def test_every_message_reads_through_rosbags_with_the_bags_types_and_through_mcap_ros2(bags, which):
    bag = bags[which]
    counts = {t.topic: t.message_count for t in bag_info(bag).topics}
    assert counts["/beam/state"] == STEPS + 1 and counts["/diagnostics"] >= 2
    assert _rosbags_counts(bag) == Counter(counts)
    assert _mcap_ros2_counts(bag) == Counter(counts)


def test_offline_bytes_equal_the_recorded_bytes_on_every_data_topic(bags):
    a, b = _by_topic(bags["recorded"]), _by_topic(bags["offline"])
    assert set(a) == set(b)
    assert {"/aero/state", "/strain_gauges/root_bending", "/diagnostics"} <= set(a)
    for topic in set(a) - {"/diagnostics"}:
        assert [m.log_time_ns for m in a[topic]] == [m.log_time_ns for m in b[topic]], topic
        for rec, off in zip(a[topic], b[topic]):
            assert len(off.data) % 4 == 0, topic
            assert rec.data == off.data, (topic, len(rec.data), len(off.data))


def test_offered_qos_is_the_same_on_every_topic(bags):
    def qos(bag):
        return {t.topic: yaml.safe_load(t.offered_qos_profiles) for t in bag_info(bag).topics}

    rec, off = qos(bags["recorded"]), qos(bags["offline"])
    assert rec == off
    assert rec["/aero/state"][0]["durability"] == "volatile"  # no stale history for late subscribers
    assert rec["/tf_static"][0]["durability"] == "transient_local"  # the latched static frames


def test_diagnostics_at_the_same_times_with_the_same_status_and_solver_figures(bags):
    from diagnostic_msgs.msg import DiagnosticArray

    def diags(bag):
        out = []
        for m in read_messages(bag, topics=["/diagnostics"]):
            d = deserialize_message(m.data, DiagnosticArray)
            (st,) = d.status
            out.append((m.log_time_ns, st.level, st.name, st.message, st.hardware_id,
                        {kv.key: kv.value for kv in st.values}))
        return out

    rec, off = diags(bags["recorded"]), diags(bags["offline"])
    assert [x[:5] for x in rec] == [x[:5] for x in off]
    assert [x[0] for x in rec] == [0, 10 * round(DT * 1e9), STEPS * round(DT * 1e9)]
    assert off[-1][3] == "finished"
    for (*_, kr), (*_, ko) in zip(rec, off):
        assert set(ko) <= set(kr)  # nothing the node does not report
        same = set(ko) - WALL_KEYS
        assert {"step", "sim_time_s", "solver_iterations", "relative_residual", "aero_linearizations"} <= same
        assert {k: kr[k] for k in same} == {k: ko[k] for k in same}


@pytest.mark.parametrize("which", ["offline", "recorded"])
def test_both_bags_carry_the_resolved_case(bags, which):
    meta = bag_custom_data(bags[which])
    assert meta["case_yaml"] == resolved_case_yaml(CASE)
    case = case_from_meta(meta)
    assert case.name == CASE and case.aero is not None and case.aero.speed == 25.0


def test_the_offline_qos_table_is_what_the_nodes_offer():
    """No graph needed: the offline writer's table against the nodes' own publisher profiles."""
    from strainbeam_ros.io.bag import DEFAULT_QOS_YAML
    from strainbeam_ros.ros import aero_node, offline
    from strainbeam_ros.ros.recorder_node import offered_profile

    def announced(p):
        return p["reliability"], p["durability"]

    (aero_state,) = yaml.safe_load(offline.OFFERED_QOS["aero/state"])
    assert announced(aero_state) == announced(offered_profile(aero_node.STATE_QOS))
    (default,) = yaml.safe_load(DEFAULT_QOS_YAML)
    assert announced(default) == ("reliable", "volatile")  # the solver's create_publisher(..., 10)


@pytest.mark.parametrize("argv, aero_state_durability", [
    (["cantilever_1m", "--modes", "3"], None),  # modal: non-empty modal coordinates
    (["free_beam_6m"], None),  # free-flying FEM: body state, empty modal fields
    (["hale_wing_aero", "--aero", "embedded"], "volatile"),  # aero/state from the solver node itself
])
def test_offline_bags_of_other_cases_read_through_rosbags_and_mcap_ros2(tmp_path, argv, aero_state_durability):
    import contextlib
    import io

    from strainbeam_ros import cli

    with contextlib.redirect_stdout(io.StringIO()):
        assert cli.main(["simulate", *argv, "--duration", "0.02", "--out", str(tmp_path / "out")]) == 0
    bag = tmp_path / "out" / "bag"
    info = bag_info(bag)
    counts = Counter({t.topic: t.message_count for t in info.topics})
    assert counts["/beam/state"] >= 3 and counts["/diagnostics"] >= 2
    assert _rosbags_counts(bag) == counts == _mcap_ros2_counts(bag)
    assert all(len(m.data) % 4 == 0 for m in read_messages(bag))
    qos = {t.topic: yaml.safe_load(t.offered_qos_profiles)[0]["durability"] for t in info.topics}
    assert qos.get("/aero/state") == aero_state_durability
