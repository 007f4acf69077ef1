"""The loopback DDS profile every process of the project starts with (ros/dds.py, config/dds/loopback.xml):
a reliable writer asks for acknowledgements often, so a node's end-of-run wait for its subscribers
(ros/stopping.flush, up to Fast DDS's default 3 s heartbeat period before) is short."""
import xml.etree.ElementTree as ET

from strainbeam_ros.ros import dds

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _seconds(el) -> float:
    return float(el.findtext("f:sec", "0", NS)) + 1e-9 * float(el.findtext("f:nanosec", "0", NS))


def test_the_default_writer_profile_sends_heartbeats_every_100_ms_at_most():
    root = ET.parse(dds.profile_path()).getroot()
    writers = [w for w in root.iter("{%s}data_writer" % NS["f"]) if w.get("is_default_profile") == "true"]
    assert len(writers) == 1, "one default data_writer profile"
    period = writers[0].find("f:times/f:heartbeatPeriod", NS)
    assert period is not None
    assert 0 < _seconds(period) <= 0.1


def test_the_profile_is_what_a_node_process_gets():
    env = {}
    assert dds.apply(env)
    assert env[dds.PROFILE_VAR] == str(dds.profile_path())
