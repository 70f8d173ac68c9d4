#!/usr/bin/env bash
# The test command (README, CI): installs system packages, builds, runs every test with CTest,
# then replays the fuzz corpora (scripts/fuzz.sh --regress).
# Tests that need ../shared/assets (or $LLANIM_ASSETS) skip with a message when it is absent.
#
# scripts/test.sh --sanitize builds into build-asan/ with AddressSanitizer and
# UndefinedBehaviorSanitizer (CMake option LLANIM_SANITIZE) and runs the same tests there; any
# finding fails its test (README "Sanitizer build"). The fuzz corpora are not replayed then: the
# fuzz targets are sanitized builds already.
set -euo pipefail
cd "$(dirname "$0")/.."
SANITIZE=0
case "${1:-}" in
  --sanitize) SANITIZE=1 ;;
  "") ;;
  *) echo "usage: scripts/test.sh [--sanitize]" >&2; exit 2 ;;
esac
bash scripts/setup.sh
if [ "$SANITIZE" = 1 ]; then
  export LLANIM_BUILD_DIR=${LLANIM_BUILD_DIR:-build-asan}
  LLANIM_CMAKE_ARGS="-DLLANIM_SANITIZE=ON" bash scripts/build.sh
  # Sanitized code runs 2-3 times slower; the per-test limit grows to match.
  (cd "$LLANIM_BUILD_DIR" && ctest --output-on-failure -j2 --timeout 1800)
  exit 0
fi
bash scripts/build.sh
BUILD_DIR=${LLANIM_BUILD_DIR:-build}
(cd "$BUILD_DIR" && ctest --output-on-failure -j2 --timeout 600)
# The fuzz targets' kept corpora, replayed once under ASan and UBSan (fuzz/README.md).
bash scripts/fuzz.sh --regress
