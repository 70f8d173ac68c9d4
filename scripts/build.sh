#!/usr/bin/env bash
# Configures and builds llanim (Release, -j2, precompiled torch header) into build/.
# Usage: scripts/build.sh [extra ninja targets]
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${LLANIM_BUILD_DIR:-build}
JOBS=${LLANIM_JOBS:-2}
if [ ! -f "$BUILD_DIR/build.ninja" ]; then
  cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release
fi
ninja -C "$BUILD_DIR" -j"$JOBS" "$@"
