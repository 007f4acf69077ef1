"""What the DDS tests share: a domain per graph, the isolated environment, node processes."""
import itertools
import os
import subprocess
import sys
import time

_count = itertools.count()


def domain() -> int:
    """A ROS_DOMAIN_ID in 20..219 for one graph; consecutive calls in a process differ."""
    return 20 + (os.getpid() * 7 + next(_count) * 37 + int(time.time() * 1000)) % 200


def env(dom: int) -> dict:
    """The environment of a node process on domain `dom`: localhost discovery, typed fields checked."""
    return dict(os.environ, ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_PYTHON_CHECK_FIELDS="1", OPENBLAS_NUM_THREADS="1")


def spawn(dom: int, module: str, *params) -> subprocess.Popen:
    """`python -m strainbeam_ros.ros.<module> --ros-args -p ...` on domain `dom`, output captured."""
    args = [sys.executable, "-m", f"strainbeam_ros.ros.{module}", "--ros-args"]
    for p in params:
        args += ["-p", p]
    return subprocess.Popen(args, env=env(dom), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
