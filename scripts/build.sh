#!/usr/bin/env bash
# Configures and builds llanim (Release, -j2, precompiled torch header) into build/.
# Usage: scripts/build.sh [extra ninja targets]
# $LLANIM_BUILD_DIR picks the build folder; $LLANIM_CMAKE_ARGS (e.g. -DLLANIM_SANITIZE=ON) are
# passed to CMake, which then reconfigures.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${LLANIM_BUILD_DIR:-build}
JOBS=${LLANIM_JOBS:-2}
if [ ! -f "$BUILD_DIR/build.ninja" ] || [ -n "${LLANIM_CMAKE_ARGS:-}" ]; then
  # shellcheck disable=SC2086  # the arguments are meant to split
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release ${LLANIM_CMAKE_ARGS:-}
fi
ninja -C "$BUILD_DIR" -j"$JOBS" "$@"
