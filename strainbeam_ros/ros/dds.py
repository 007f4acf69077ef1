"""Loopback by default: the DDS transport every process of the project starts with.

With `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`, rmw_fastrtps (Jazzy) keeps discovery on the host
but appends a UDPv4 transport of its own without an interface whitelist: its sockets bind 0.0.0.0
and the machine's LAN address.  So, unless the user chose otherwise, the project points Fast DDS
(2.14 reads `FASTRTPS_DEFAULT_PROFILES_FILE`) at `config/dds/loopback.xml` (shared memory, UDPv4
whitelisted to 127.0.0.1, unicast discovery to 127.0.0.1, no multicast) and leaves the range to
it (`SYSTEM_DEFAULT`: rmw adds nothing).  Such a participant still discovers LOCALHOST ones.

`apply()` runs when `strainbeam_ros.ros` is imported, before any rclpy.init of the process: every
node started alone (`python -m strainbeam_ros.ros.solver_node`), the launcher and the CLI's
graph commands get it.  It changes nothing when
  - `STRAINBEAM_DDS=network` (what `strainbeam launch --network` gives its nodes),
  - `FASTRTPS_DEFAULT_PROFILES_FILE` names another profile (the user's own transport),
  - the range is one the user set other than LOCALHOST (SUBNET, OFF, SYSTEM_DEFAULT): the profile
    is then not applied either, that range is the user's choice.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

PROFILE_VAR = "FASTRTPS_DEFAULT_PROFILES_FILE"
RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
MODE_VAR = "STRAINBEAM_DDS"  # loopback (default) | network
_SAVED_RANGE = "STRAINBEAM_DDS_USER_RANGE"  # the range the user had, restored by network()


def profile_path() -> Path:
    """config/dds/loopback.xml of the checkout, or of the installed share folder."""
    here = Path(__file__).resolve().parents[2] / "config" / "dds" / "loopback.xml"
    if here.is_file():
        return here
    return Path(sys.prefix) / "share" / "strainbeam_ros" / "config" / "dds" / "loopback.xml"


def apply(environ=None) -> bool:
    """Make `environ` (default os.environ) loopback-only; True if it is (now or already)."""
    env = os.environ if environ is None else environ
    if env.get(MODE_VAR) == "network":
        return False
    ours = str(profile_path())
    if env.get(PROFILE_VAR) not in (None, "", ours):
        return False
    rng = env.get(RANGE_VAR, "")
    if env.get(PROFILE_VAR) == ours and rng == "SYSTEM_DEFAULT":
        return True
    if rng not in ("", "LOCALHOST"):
        return False
    if not Path(ours).is_file():
        return False
    env[_SAVED_RANGE] = rng
    env[PROFILE_VAR] = ours
    env[RANGE_VAR] = "SYSTEM_DEFAULT"
    env[MODE_VAR] = "loopback"
    return True


def network(environ=None) -> dict:
    """`environ` with the normal interfaces (what the user had before apply()): `launch --network`."""
    env = dict(os.environ if environ is None else environ)
    if env.get(PROFILE_VAR) == str(profile_path()):
        del env[PROFILE_VAR]
        saved = env.pop(_SAVED_RANGE, "")
        if saved:
            env[RANGE_VAR] = saved
        else:
            env.pop(RANGE_VAR, None)
    env[MODE_VAR] = "network"
    return env
