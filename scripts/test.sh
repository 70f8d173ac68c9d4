#!/usr/bin/env bash
# The test command (README, CI): installs system packages, builds, runs every test with CTest,
# then replays the fuzz corpora (scripts/fuzz.sh --regress).
# Tests that need ../shared/assets (or $LLANIM_ASSETS) skip with a message when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
BUILD_DIR=${LLANIM_BUILD_DIR:-build}
(cd "$BUILD_DIR" && ctest --output-on-failure -j2 --timeout 600)
# The fuzz targets' kept corpora, replayed once under ASan and UBSan (fuzz/README.md).
bash scripts/fuzz.sh --regress
