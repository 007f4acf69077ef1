"""What the DDS tests share: a domain per graph, the isolated environment, node processes.

Every DDS test takes its ROS_DOMAIN_ID from `domain()`."""
import collections
import fcntl
import itertools
import os
import subprocess
import sys
import tempfile
import time

from strainbeam_ros.ros import dds

# the project's loopback-only DDS transport (ros/dds.py), for this process's probes and for every
# node it starts (they apply it themselves too)
dds.apply()

FIRST, COUNT = 20, 200  # domains 20..219
HELD = 4  # domains a process keeps from the others: the ones its latest tests use
LOCKS = os.path.join(tempfile.gettempdir(), "strainbeam_ros-domains")
_count = itertools.count()
_used: set[int] = set()
_held: collections.deque = collections.deque()  # (domain, locked file descriptor), newest last
_pinned: list = []  # (domain, locked file descriptor) kept for the process's life


def _reserve(d: int, pin: bool = False) -> bool:
    """Domain d for this process alone among the test processes of this machine (an flock on a file per
    domain, released when the process ends or has taken HELD newer ones): two suites run side by side
    would otherwise hear each other's graphs."""
    os.makedirs(LOCKS, exist_ok=True)
    fd = os.open(os.path.join(LOCKS, str(d)), os.O_CREAT | os.O_RDWR, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return False
    if pin:
        _pinned.append((d, fd))
        return True
    _held.append((d, fd))
    while len(_held) > HELD:
        os.close(_held.popleft()[1])
    return True


def domain() -> int:
    """A ROS_DOMAIN_ID in 20..219 for one graph that no other test process on the machine is using (see
    _reserve; if every one is taken, any).  Concurrent test processes start at different places (pid and
    clock); within a process no domain is handed out twice until all 200 have been."""
    if len(_used) >= COUNT:
        _used.clear()
    base = os.getpid() * 7 + int(time.time() * 1000)
    free = [FIRST + (base + next(_count) * 37) % COUNT for _ in range(COUNT)]  # 37 and 200: every domain once
    free = [d for d in free if d not in _used]
    d = next((d for d in free if _reserve(d)), free[0])
    _used.add(d)
    return d


def pinned_domain() -> int:
    """A domain this process keeps for its whole life, for the graphs its tests make in-process on the
    environment's ROS_DOMAIN_ID: each worker of a parallel run (tests/conftest.py) takes one, so the
    workers' in-process nodes do not hear each other."""
    base = os.getpid() * 7 + int(time.time() * 1000)
    free = [FIRST + (base + k * 37) % COUNT for k in range(COUNT)]
    d = next((d for d in free if d not in _used and _reserve(d, pin=True)), None)
    if d is None:
        raise RuntimeError(f"every ROS domain in {FIRST}..{FIRST + COUNT - 1} is taken by other test processes")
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


def terminate(procs, timeout=10.0) -> None:
    """SIGTERM to each of the node processes `procs` still running, and wait for it (a failed check must not
    leave nodes on the domain)."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
            p.wait(timeout=timeout)


def spin_until_exit(ex, proc, timeout=60.0, drain=40):
    """Spin the probe's executor until the node's process ends (at most `timeout` s), then `drain` short spins
    for what is still in flight; the node must exit 0 (its captured output is the failure message)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end and proc.poll() is None:
        ex.spin_once(timeout_sec=0.05)
    for _ in range(drain):
        ex.spin_once(timeout_sec=0.02)
    assert proc.wait(timeout=30) == 0, proc.stdout.read()
