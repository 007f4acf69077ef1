#!/usr/bin/env bash
# scripts/warmup.sh — compile the step kernels into numba's cache (or load them when it is warm), once,
# for every process that follows: about two minutes on one core on a fresh checkout, seconds afterwards.
# With STRAINBEAM_WARMUP_STATUS set, that file says "running", then the exit code (scripts/test.sh runs
# this in the background beside the tests that need no kernel; bootstrap.sh may start it early).
set -uo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
STATUS="${STRAINBEAM_WARMUP_STATUS:-}"
[[ -z "$STATUS" ]] || echo running >"$STATUS"
"$ROOT/.venv/bin/python" -m strainbeam_ros.core.step.warmup >&2
rc=$?
[[ -z "$STATUS" ]] || echo "$rc" >"$STATUS"
exit $rc
