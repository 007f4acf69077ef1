"""ROS-dependent test modules import ROS through `require_ros`: a missing or broken ROS install is
an error (the suite fails), not a silent skip.  Set STRAINBEAM_ALLOW_NO_ROS=1 to skip those
modules deliberately (a machine without ROS 2); CI (scripts/test.sh) never sets it."""
import importlib
import os

import pytest

ALLOW = "STRAINBEAM_ALLOW_NO_ROS"


def require_ros(module: str = "rclpy"):
    """Import and return `module`; when it cannot be imported, raise, or skip the calling module
    if STRAINBEAM_ALLOW_NO_ROS=1."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        if os.environ.get(ALLOW) == "1":
            pytest.skip(f"{module} not importable ({e}); skipped because {ALLOW}=1", allow_module_level=True)
        raise ImportError(f"{module} is needed by this test module and cannot be imported ({e}); "
                          f"set {ALLOW}=1 to skip ROS tests on a machine without ROS 2") from e
