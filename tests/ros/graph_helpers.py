"""What the DDS tests share: a domain per graph, the isolated environment, node processes.

Every DDS test takes its ROS_DOMAIN_ID from `domain()`."""
import itertools
import os
import subprocess
import sys
import time

from strainbeam_ros.ros import dds

# the project's loopback-only DDS transport (ros/dds.py), for this process's probes and for every
# node it starts (they apply it themselves too)
dds.apply()

FIRST, COUNT = 20, 200  # domains 20..219
_count = itertools.count()
_used: set[int] = set()


def domain() -> int:
    """A ROS_DOMAIN_ID in 20..219 for one graph.  Concurrent test processes start at different places
    (pid and clock); within a process no domain is handed out twice until all 200 have been."""
    if len(_used) >= COUNT:
        _used.clear()
    base = os.getpid() * 7 + int(time.time() * 1000)
    while True:
        d = FIRST + (base + next(_count) * 37) % COUNT
        if d not in _used:
            _used.add(d)
            return d


def env(dom: int) -> dict:
    """The environment of a node process on domain `dom`: localhost discovery (on loopback only, ros/dds.py),
    typed fields checked."""
    return dict(os.environ, ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_PYTHON_CHECK_FIELDS="1", OPENBLAS_NUM_THREADS="1")


def spawn(dom: int, module: str, *params) -> subprocess.Popen:
    """`python -m strainbeam_ros.ros.<module> --ros-args -p ...` on domain `dom`, output captured."""
    args = [sys.executable, "-m", f"strainbeam_ros.ros.{module}", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env(dom), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
