#!/usr/bin/env bash
# scripts/mutation.sh — the mutation check (benchmarks/mutation_check.py): plants a fixed list of
# realistic one-line bugs, one at a time, in a temporary copy of the committed tree and reports
# which ones the fast tests miss.  Not part of CI's test run.  Arguments go to the check
# (--list, --only ID ..., --worktree, --json FILE).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exec "$ROOT/.venv/bin/python" "$ROOT/benchmarks/mutation_check.py" "$@"
