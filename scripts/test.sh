#!/usr/bin/env bash
# scripts/test.sh — bootstrap .venv/ (if needed), then run the test suite.
# Extra arguments are passed on to pytest, e.g. `scripts/test.sh -k beam -x`.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
# Compile the step kernels once for the whole suite (about two minutes on one core on a fresh checkout,
# cached in __pycache__ afterwards): every test process and node then loads them instead of compiling.
# The compile (scripts/warmup.sh) runs beside other work and holds an exclusive lock on
# $STRAINBEAM_WARMUP_LOCK until it is done: on a fresh machine bootstrap.sh starts it as soon as the
# Python packages are in, beside the interface build; tests/conftest.py runs first the test files that
# need no kernel, then has each worker wait on the lock before its first test that does.
mkdir -p "$ROOT/build"
export STRAINBEAM_WARMUP_LOCK="$ROOT/build/warmup.lock"
export STRAINBEAM_WARMUP_STATUS="$ROOT/build/warmup.status"
rm -f "$STRAINBEAM_WARMUP_STATUS"
exec 8>"$STRAINBEAM_WARMUP_LOCK"
flock -x 8
# the warm-up inherits descriptor 8, and with it the lock
BOOTSTRAP_PACKAGES_READY="$ROOT/scripts/warmup.sh" "$ROOT/scripts/bootstrap.sh"
if [[ ! -e "$STRAINBEAM_WARMUP_STATUS" ]]; then  # the venv was there already: start it here
    # drop a stale kernel cache first (the step package does it on import), before the warm-up and the
    # test processes both start and could race to do it
    "$ROOT/.venv/bin/python" -c "import strainbeam_ros.core.step"
    "$ROOT/scripts/warmup.sh" &
fi
exec 8>&-  # this shell lets go of its copy of the lock
# Jazzy does not type-check message fields unless asked to.
export ROS_PYTHON_CHECK_FIELDS=1
# Keep DDS discovery on this host; a per-run domain (overridable) keeps
# concurrent test runs from seeing each other.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}"
# Two pytest-xdist workers, a test file to each at a time (module fixtures are computed once): most tests
# wait on node processes and DDS, so two keep both cores busy. STRAINBEAM_TEST_WORKERS=0 runs serially;
# each worker takes its own ROS domain for in-process nodes, and the files go out in tests/conftest.py's
# order (the kernel-free ones first, beside the warm-up), not xdist's largest-file-first.
rc=0
"$ROOT/.venv/bin/python" -m pytest tests -n "${STRAINBEAM_TEST_WORKERS:-2}" --dist loadfile --no-loadscope-reorder "$@" \
    || rc=$?
flock -s "$STRAINBEAM_WARMUP_LOCK" true  # the warm-up's end
if [[ "$(cat "$STRAINBEAM_WARMUP_STATUS" 2>/dev/null)" != 0 ]]; then
    echo "test.sh: the kernel warm-up failed (its error is above)" >&2
    [[ $rc != 0 ]] || rc=1
fi
exit $rc
