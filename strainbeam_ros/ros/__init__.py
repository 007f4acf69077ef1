"""ROS 2 adapters over the numerical core: the only package that imports rclpy and messages."""
from . import dds as _dds

_dds.apply()  # loopback-only DDS unless the user chose otherwise: before any rclpy.init (ros/dds.py)
