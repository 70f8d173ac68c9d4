#!/usr/bin/env bash
# The main job on the embedded demo corpus: installs, builds, writes the synthetic GENEA-layout
# corpus and prepares the motion cache. Outputs go to ${LLANIM_DEMO_DIR:-demo-out}/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh llanim
BUILD_DIR=${LLANIM_BUILD_DIR:-build}
OUT=${LLANIM_DEMO_DIR:-demo-out}
LLANIM="$BUILD_DIR/llanim"
mkdir -p "$OUT"

"$LLANIM" doctor
echo
echo "== 1. synthetic corpus -> $OUT/corpus"
"$LLANIM" synth --out "$OUT/corpus" --force
echo
echo "== 2. motion cache -> $OUT/cache"
"$LLANIM" prepare --data "$OUT/corpus" --out "$OUT/cache"
echo
echo "demo done: corpus in $OUT/corpus, cache in $OUT/cache"
