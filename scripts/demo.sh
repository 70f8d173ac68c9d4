#!/usr/bin/env bash
# The main job on the embedded demo corpus, end to end on a fresh machine (about 10 minutes on
# 2 cores after the build): installs and builds, writes the synthetic GENEA-layout corpus, prepares the motion
# cache, makes a tiny Llama-architecture model with a BPE tokenizer trained on the corpus,
# extracts text features with it and the built-in audio features, then `llanim sweep` trains the
# four LLAnimation variants at demo size, generates the val split with each, evaluates them and
# prints the comparison table in the form of the paper's Table 1, then writes the HTML report
# (3D player, training curves, tables) and the pairwise study page, and last animates an espeak-ng
# recording without a transcript (words recognised) and renders it to MP4.
# Outputs go to ${LLANIM_DEMO_DIR:-demo-out}/; a rerun reuses what is already there.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh llanim
BUILD_DIR=${LLANIM_BUILD_DIR:-build}
OUT=${LLANIM_DEMO_DIR:-demo-out}
LLANIM="$BUILD_DIR/llanim"
mkdir -p "$OUT"
SECONDS=0

"$LLANIM" doctor
echo
echo "== 1. synthetic corpus -> $OUT/corpus"
[ -f "$OUT/corpus/manifest.json" ] || "$LLANIM" synth --out "$OUT/corpus" --force
echo
echo "== 2. motion cache -> $OUT/cache"
"$LLANIM" prepare --data "$OUT/corpus" --out "$OUT/cache"
echo
echo "== 3. tiny Llama + BPE tokenizer trained on the corpus -> $OUT/tiny-llm"
[ -f "$OUT/tiny-llm/model.safetensors" ] || "$LLANIM" make-tiny-llm --data "$OUT/corpus" --out "$OUT/tiny-llm"
echo
echo "== 4. text features (word-level, last BPE token) -> $OUT/cache"
"$LLANIM" embed-text --model "$OUT/tiny-llm" --tokenizer "$OUT/tiny-llm/tokenizer.model" \
  --data "$OUT/corpus" --out "$OUT/cache"
echo
echo "== 5. built-in audio features -> $OUT/cache"
"$LLANIM" embed-audio --data "$OUT/corpus" --out "$OUT/cache"
echo
echo "== 6. ablation: train, generate and evaluate the four variants -> $OUT/sweep"
"$LLANIM" sweep --config configs/demo_ablation.yaml --out "$OUT/sweep" \
  --set "train.cache=$OUT/cache" --set "data.root=$OUT/corpus"
echo
echo "== 7. the report and the pairwise study page -> $OUT/report, $OUT/study (open index.html in a browser)"
"$LLANIM" report --runs "$OUT/sweep" --out "$OUT/report"
"$LLANIM" study-page --runs "$OUT/sweep" --clips val_2023_v0_000,val_2023_v0_001,val_2023_v0_002 --out "$OUT/study"
echo
echo "== 8. your own recording: an espeak-ng sentence, animated without a transcript, rendered -> $OUT/own/speech.mp4"
if command -v espeak-ng >/dev/null 2>&1; then
  mkdir -p "$OUT/own"
  espeak-ng -v en-us -s 140 -w "$OUT/own/speech.wav" \
    "Yes, I think you should see it. No, it was really big, and then you came to me and we laughed about it."
  "$LLANIM" animate --run "$OUT/sweep/text-seed1" --wav "$OUT/own/speech.wav" --out "$OUT/own/speech.bvh"
  "$LLANIM" render --bvh "$OUT/own/speech.bvh" --wav "$OUT/own/speech.wav" \
    --transcript "$OUT/own/speech.words.tsv" --out "$OUT/own/speech.mp4"
else
  echo "(espeak-ng not installed: skipped)"
fi
echo
echo "demo done in ${SECONDS} s: table in $OUT/sweep/table.md (also .csv, .tex); runs in $OUT/sweep/<variant>-seed1/;"
echo "report in $OUT/report/index.html, study page in $OUT/study/index.html, a rendered recording in $OUT/own/speech.mp4"
