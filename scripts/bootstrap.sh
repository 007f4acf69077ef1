#!/usr/bin/env bash
# scripts/bootstrap.sh — create/refresh the project's virtualenv in .venv/.
#
# Idempotent. The venv is (re)built from scratch when it is missing or STALE:
# stale means .venv/.stamp does not hold the sha256 of
#   requirements.lock + setup.py + package.xml + setup.cfg
# (concatenated in that order), followed by every file under msg_defs/ (path
# and contents, sorted by path), so that changing a message rebuilds. When
# fresh, it only hashes those small files and exits (a few milliseconds).
#
# The slow path installs requirements.lock and the package, then builds the
# ROS 2 interface package msg_defs/ (strainbeam_msgs) into the venv prefix with
# plain CMake (needs cmake >= 3.16, a C/C++ compiler and the Python 3.11
# headers) and checks that `import strainbeam_msgs.msg` works. Everything it
# installs, and this package's sources, get their bytecode (.pyc) written once.
#
# All progress goes to stderr: stdout stays clean for commands that print JSON.
#
# Environment:
#   STRAINBEAM_PYTHON    interpreter to build the venv with (default python3.11,
#                        falling back to python3); must be CPython 3.11.
#   BOOTSTRAP_VERBOSE=1  show pip's and CMake's full output (still on stderr;
#                        otherwise CMake's goes to build/msg_defs.log and is
#                        shown only on failure).
#   BOOTSTRAP_FORCE=1    rebuild even if the stamp matches.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMP="$VENV/.stamp"
STAMP_INPUTS=(requirements.lock setup.py package.xml setup.cfg)
MSG_DIR=msg_defs   # every file below it is a stamp input too

log() { printf 'bootstrap: [%3d s] %s\n' "$SECONDS" "$*" >&2; }
die() { log "ERROR: $*"; exit 1; }

compute_stamp() {
    (
        cd "$ROOT"
        cat "${STAMP_INPUTS[@]}"
        # msg_defs/**: name + contents, in a locale-independent order.
        find "$MSG_DIR" -type f -print0 | LC_ALL=C sort -z |
            while IFS= read -r -d '' f; do printf '\n== %s\n' "$f"; cat "$f"; done
    ) | sha256sum | cut -d' ' -f1
}

is_fresh() {
    [[ "${BOOTSTRAP_FORCE:-0}" != 1 ]] || return 1
    [[ -x "$VENV/bin/python" && -e "$VENV/bin/strainbeam" && -f "$STAMP" ]] || return 1
    [[ -f "$VENV/share/strainbeam_msgs/package.xml" && -f "$VENV/share/tf2_msgs/package.xml" ]] || return 1
    [[ "$(<"$STAMP")" == "$WANT" ]]
}

# --------------------------------------------------------------------------
# Build the ROS 2 interface package in msg_defs/ (strainbeam_msgs, ament_cmake
# + rosidl) into the venv prefix with plain CMake (shared/notes/ros-from-pypi.md).
# The build wheels (ros-jazzy-ament-cmake, rosidl generators, catkin-pkg, ...)
# are pinned in requirements.lock; msg_defs/CMakeLists.txt carries the
# workaround for the wheels' bogus /opt/python/cp311-cp311/include/python3.11
# include path. Afterwards no environment variables are needed at run time.
# --------------------------------------------------------------------------
# The interface packages, in build order: tf2_msgs (TFMessage only, not among the wheels) and
# strainbeam_msgs; each is its own CMake project with its own build tree and log.
INTERFACE_PACKAGES=("tf2_msgs:$MSG_DIR/tf2_msgs" "strainbeam_msgs:$MSG_DIR")

build_interface() {
    local name="$1" src="$2"
    local build_dir="$ROOT/build/msg_defs-$name" build_log="$ROOT/build/msg_defs-$name.log"
    log "building $src/ ($name) into $VENV"
    # Fresh build tree: the venv was just recreated, and a cache from another
    # checkout/venv path would make CMake refuse to configure.
    rm -rf "$build_dir" "$build_log"
    mkdir -p "$ROOT/build"
    local rc=0
    (
        # Build only against the venv, not against a ROS sourced in the shell.
        unset AMENT_PREFIX_PATH CMAKE_PREFIX_PATH COLCON_PREFIX_PATH PYTHONPATH
        # (set -e does not apply inside an `|| rc=$?` list: chain with &&.)
        cmake -S "$ROOT/$src" -B "$build_dir" \
            -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
            -DPython3_EXECUTABLE="$VENV/bin/python" -DBUILD_TESTING=OFF &&
            cmake --build "$build_dir" -j2 &&
            cmake --install "$build_dir"
    ) >"$build_log" 2>&1 || rc=$?
    if [[ "${BOOTSTRAP_VERBOSE:-0}" == 1 || $rc != 0 ]]; then
        cat "$build_log" >&2
    fi
    [[ $rc == 0 ]] || die "building $src/ failed (exit $rc); log above and in $build_log"
}

build_interfaces() {
    local entry
    for entry in "${INTERFACE_PACKAGES[@]}"; do
        build_interface "${entry%%:*}" "${entry#*:}"
    done
    # Must work from the bare venv interpreter, without any ROS environment.
    env -u AMENT_PREFIX_PATH -u PYTHONPATH -u LD_LIBRARY_PATH \
        "$VENV/bin/python" -c "import strainbeam_msgs.msg, strainbeam_msgs.srv, tf2_msgs.msg" >&2 \
        || die "interfaces built but '$VENV/bin/python -c \"import strainbeam_msgs.msg, strainbeam_msgs.srv, tf2_msgs.msg\"' fails"
}
# --------------------------------------------------------------------------

# --------------------------------------------------------------------------
# System packages: rerun's headless screenshots render with Vulkan on the CPU
# (lavapipe, Debian's mesa-vulkan-drivers; shared/notes/rerun.md). Installed
# with apt when missing and we are root; otherwise a warning (the screenshot
# tests then say what is missing).
# --------------------------------------------------------------------------
ensure_system_packages() {
    dpkg -s mesa-vulkan-drivers >/dev/null 2>&1 && return 0
    if [[ "$(id -u)" == 0 ]] && command -v apt-get >/dev/null 2>&1; then
        log "installing mesa-vulkan-drivers (apt, for headless rerun screenshots)"
        { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
            mesa-vulkan-drivers; } >&2 || log "WARNING: apt-get install mesa-vulkan-drivers failed"
    else
        log "WARNING: mesa-vulkan-drivers is not installed (needed for headless rerun screenshots)"
    fi
}
ensure_system_packages

WANT="$(compute_stamp)"
if is_fresh; then
    exit 0
fi

# Slow path: serialise concurrent bootstraps (e.g. run.sh and test.sh started
# together) on a lock of the repo root directory, then re-check.
if command -v flock >/dev/null 2>&1; then
    exec 9<"$ROOT"
    flock 9
    if is_fresh; then
        exit 0
    fi
fi

START=$SECONDS

PY="${STRAINBEAM_PYTHON:-}"
if [[ -z "$PY" ]]; then
    if command -v python3.11 >/dev/null 2>&1; then PY=python3.11; else PY=python3; fi
fi
command -v "$PY" >/dev/null 2>&1 || die "interpreter '$PY' not found (set STRAINBEAM_PYTHON)"
"$PY" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)' \
    || die "$PY is $("$PY" -V 2>&1), need Python 3.11 (set STRAINBEAM_PYTHON)"
# Tools for build_interfaces, checked before spending time on pip.
command -v cmake >/dev/null 2>&1 || die "cmake not found (needed to build msg_defs/)"
command -v c++ >/dev/null 2>&1 || command -v g++ >/dev/null 2>&1 \
    || die "no C++ compiler (c++/g++) found (needed to build msg_defs/)"

PIP_Q=(-q)
[[ "${BOOTSTRAP_VERBOSE:-0}" == 1 ]] && PIP_Q=()

if [[ -d "$VENV" ]]; then
    log "venv stale or incomplete: rebuilding $VENV"
    rm -rf "$VENV"
else
    log "creating $VENV"
fi
"$PY" -m venv "$VENV" >&2

# requirements.lock goes in with uv (pinned in the lock itself): it downloads and unpacks the wheels in
# parallel, ~10 s against pip's ~80 s on a cold cache, and installs the same set. pip is the fallback.
UV_PIN="$(grep -E '^uv==' "$ROOT/requirements.lock" || true)"
installed_with_uv=0
if [[ -n "$UV_PIN" ]] &&
    "$VENV/bin/python" -m pip install --no-input --disable-pip-version-check -q "$UV_PIN" >&2; then
    log "installing requirements.lock with $UV_PIN"
    UV_Q=(-q)
    [[ "${BOOTSTRAP_VERBOSE:-0}" == 1 ]] && UV_Q=()
    # --compile-bytecode: uv leaves no .pyc behind (pip writes them), so every process would compile its
    # imports from source: 3.5 s instead of 1.2 s to import a node, in every node and test process, and
    # in all of them when PYTHONDONTWRITEBYTECODE is set.
    if "$VENV/bin/uv" pip install "${UV_Q[@]}" --compile-bytecode --python "$VENV/bin/python" \
        -r "$ROOT/requirements.lock" >&2; then
        installed_with_uv=1
    else
        log "WARNING: uv could not install requirements.lock; trying pip"
    fi
fi
if [[ $installed_with_uv == 0 ]]; then
    log "installing requirements.lock with pip (about 80 s)"
    "$VENV/bin/python" -m pip install --no-input --disable-pip-version-check "${PIP_Q[@]}" \
        -r "$ROOT/requirements.lock" >&2
fi

log "installing strainbeam_ros (editable)"
# --no-build-isolation: build with the setuptools pinned in requirements.lock
# instead of fetching an unpinned one.
"$VENV/bin/python" -m pip install --no-input --disable-pip-version-check "${PIP_Q[@]}" \
    --no-deps --no-build-isolation -e "$ROOT" >&2

# A caller's work that needs only the Python packages runs beside the interface build (scripts/test.sh:
# the kernel compile, a few minutes on one core); it must not hold this script's lock (descriptor 9).
if [[ -n "${BOOTSTRAP_PACKAGES_READY:-}" ]]; then
    log "starting $BOOTSTRAP_PACKAGES_READY beside the interface build"
    "$BOOTSTRAP_PACKAGES_READY" 9<&- &
fi

build_interfaces

# the bytecode of what uv did not install (the interface package, this package's own sources): a module
# whose .pyc is out of date is still compiled from source, in memory, where the cache cannot be written
"$VENV/bin/python" -m compileall -q -j 0 "$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_path("purelib"))')" \
    "$ROOT/strainbeam_ros" >/dev/null || log "WARNING: compileall failed; modules compile at import"

[[ -e "$VENV/bin/strainbeam" ]] \
    || die "$VENV/bin/strainbeam missing after install (check setup.cfg [develop]/[install] script dirs)"

printf '%s\n' "$WANT" >"$STAMP"
log "done in $((SECONDS - START)) s"
