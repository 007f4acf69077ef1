#!/usr/bin/env bash
# scripts/run.sh — main job: bootstrap .venv/ (if needed), then launch the service on the
# paper's HALE wing at 25 m/s (config/cases/hale_wing_aero.yaml: solver node + aero node in
# their own processes, every topic recorded into runs/hale_wing_aero-<time>/, a
# rosbag2-compatible MCAP bag). Extra arguments go to `strainbeam launch`, e.g.
#   scripts/run.sh --duration 10 --pace realtime
# Ctrl-C stops every node and finalizes the bag.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
"$ROOT/scripts/bootstrap.sh"
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
# compile the step kernels once (about a minute on a fresh checkout; cached afterwards), so that
# no node waits on the compiler mid-run
"$ROOT/.venv/bin/python" -m strainbeam_ros.core.step.warmup >&2
# keep the demo graph on this host unless the caller chose otherwise: discovery on localhost, and
# every DDS socket on loopback (config/dds/loopback.xml; the launcher and the nodes apply it too,
# strainbeam_ros/ros/dds.py; `scripts/run.sh --network` uses the normal interfaces)
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$ROOT/config/dds/loopback.xml}"
OUT="runs/hale_wing_aero-$(date +%Y%m%d-%H%M%S)"
mkdir -p runs
exec "$ROOT/.venv/bin/strainbeam" launch config/cases/hale_wing_aero.yaml --record "$OUT" "$@"
