"""rosbag2-compatible (Jazzy, MCAP storage) bags without ROS: write, read, summarize, repair.

    BagWriter(path, ...)           a bag folder: <name>_0.mcap (+ _1, ... when split) + metadata.yaml
    read_messages(path, ...)       BagMessage(topic, type_name, log_time_ns, publish_time_ns, data)
    bag_info(path) -> BagInfo      topics, counts, QoS, times; finalized or where a cut file stops
    repair(path, out) -> BagInfo   what is readable of a truncated bag, as a new finalized bag

No rclpy here: types come from the installed share/<pkg>/msg files (types.py).  docs/recording.md
describes the layout, the log-time rule and the loss bound after SIGKILL.
"""
from .reader import (BagInfo, BagMessage, BagReadError, MissingBagFileWarning, TopicInfo, bag_files, bag_info,
                     missing_files_message, read_messages, repair, topic_schemas)
from .types import UnknownTypeError, has_leading_stamp, leading_stamp_ns, stamp_offset
from .writer import DEFAULT_QOS_YAML, BagWriteError, BagWriter, qos_profile, qos_yaml

__all__ = ["BagInfo", "BagMessage", "BagReadError", "BagWriteError", "BagWriter", "DEFAULT_QOS_YAML",
           "MissingBagFileWarning", "TopicInfo", "UnknownTypeError", "bag_files", "bag_info", "missing_files_message",
           "topic_schemas", "has_leading_stamp", "leading_stamp_ns", "stamp_offset", "qos_profile", "qos_yaml",
           "read_messages", "repair"]
