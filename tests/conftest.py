"""Shared pytest configuration: the `slow` marker, the repository root, and the order of the test files
beside the kernel warm-up."""
import fcntl
import os
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: long-running test (deselect with -m 'not slow')")
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # scripts/test.sh runs the suite on pytest-xdist workers that share one environment; the tests that
        # make nodes in-process use its ROS_DOMAIN_ID, so each worker takes a domain of its own
        sys.path.insert(0, str(REPO_ROOT / "tests" / "ros"))
        import graph_helpers

        os.environ["ROS_DOMAIN_ID"] = str(graph_helpers.pinned_domain())


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root (holds setup.py, config/, strainbeam_ros/)."""
    return REPO_ROOT


# Test files none of whose tests, fixtures or processes lay out a structure for the compiled step (found
# by tracing the suite's calls of step.s0_layout.build).  scripts/test.sh compiles the kernels beside
# the tests (about two minutes on one core on a fresh checkout); these run first, on the other core.
# A file wrongly listed here only compiles the kernels a second time; a file missing from it waits.
KERNEL_FREE = frozenset((
    "tests/cli/test_config.py",
    "tests/cli/test_schema.py",
    "tests/core/aero/test_aero_airfoil.py",
    "tests/core/aero/test_aero_atmosphere.py",
    "tests/core/aero/test_aero_gusts.py",
    "tests/core/aero/test_aero_peters.py",
    "tests/core/aero/test_strips_offset_axis.py",
    "tests/core/test_no_ros_import.py",
    "tests/core/test_sensors.py",
    "tests/core/test_strain_feedback.py",
    "tests/io/test_bag.py",
    "tests/io/test_bag_reading_rules.py",
    "tests/io/test_foxglove_layout.py",
    "tests/io/test_recorder_split.py",
    "tests/io/test_split_bags.py",
    "tests/ros/test_frames_messages.py",
    "tests/ros/test_graph_helpers.py",
    "tests/ros/test_input_messages.py",
    "tests/ros/test_msgs.py",
    "tests/ros/test_pacing.py",
    "tests/ros/test_rep103_poses.py",
    "tests/ros/test_replay.py",
    "tests/sweep/test_sweep_plots.py",
    "tests/sweep/test_sweep_spec.py",
))
# The longest files (a minute or more of one worker's time each) first once the kernels are ready, so
# that the two workers do not end the run waiting on one of them.
LONGEST_FIRST = (
    "tests/ros/test_faults_graph.py",
    "tests/ros/test_aero_node.py",
    "tests/ros/test_controller_loop.py",
    "tests/ros/test_attitude_hold_loop.py",
    "tests/cli/test_guards.py",
    "tests/cli/test_cli.py",
    "tests/core/aero/test_lco.py",
    "tests/sweep/test_sweep_cli.py",
    "tests/sweep/test_sweep_external.py",
)


def _rel(path) -> str:
    return Path(path).resolve().relative_to(REPO_ROOT).as_posix()


def pytest_collection_modifyitems(session, config, items):
    # stable: the kernel-free files first, then the longest, each file's tests in their own order
    # (scripts/test.sh has xdist's loadfile hand the files out in this order: --no-loadscope-reorder;
    # every worker sorts the same collection the same way)
    def rank(item):
        f = _rel(item.path)
        if f in KERNEL_FREE:
            return (0, 0)
        return (1, LONGEST_FIRST.index(f)) if f in LONGEST_FIRST else (2, 0)

    items.sort(key=rank)


_kernels_ready = False


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """Before the first test of this process that may need the compiled step (and before its fixtures,
    which start nodes and clusters), wait for scripts/test.sh's warm-up to let go of its lock."""
    global _kernels_ready
    lock = os.environ.get("STRAINBEAM_WARMUP_LOCK")
    if _kernels_ready or not lock or _rel(item.path) in KERNEL_FREE:
        return
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        _kernels_ready = True  # no warm-up running
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH)
    finally:
        os.close(fd)
    _kernels_ready = True
