"""Shared pytest configuration: the `slow` marker and the repository root."""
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
