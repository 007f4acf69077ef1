#!/usr/bin/env bash
# scripts/test.sh — bootstrap .venv/ (if needed), then run the test suite.
# Extra arguments are passed on to pytest, e.g. `scripts/test.sh -k beam -x`.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/scripts/bootstrap.sh"
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
# Compile the step kernels once for the whole suite (about a minute on a fresh checkout, cached in
# __pycache__ afterwards): every test process and node then loads them instead of compiling.
"$ROOT/.venv/bin/python" -m strainbeam_ros.core.step.warmup >&2
# Jazzy does not type-check message fields unless asked to.
export ROS_PYTHON_CHECK_FIELDS=1
# Keep DDS discovery on this host; a per-run domain (overridable) keeps
# concurrent test runs from seeing each other.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
# Two pytest-xdist workers, a test file to each at a time (module fixtures are computed once): most tests
# wait on node processes and DDS, so two keep both cores busy. STRAINBEAM_TEST_WORKERS=0 runs serially;
# each worker takes its own ROS domain for in-process nodes (tests/conftest.py).
exec "$ROOT/.venv/bin/python" -m pytest tests -n "${STRAINBEAM_TEST_WORKERS:-2}" --dist loadfile "$@"
