#!/usr/bin/env bash
# Configure and build volseg into build/ (or $VOLSEG_BUILD_DIR). Uses ccache when present.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${VOLSEG_BUILD_DIR:-build}
BUILD_TYPE=${VOLSEG_BUILD_TYPE:-RelWithDebInfo}
JOBS=${VOLSEG_JOBS:-$(nproc)}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE="$BUILD_TYPE" "$@" >/dev/null
ninja -C "$BUILD_DIR" -j "$JOBS"
