#!/usr/bin/env bash
# The paper's Table 1 in one command (README "The paper's run"): from a GENEA 2023 download and a
# Llama-2-7B checkpoint, every stage through the four-variant sweep and its tables.
#
#   scripts/paper.sh GENEA_DIR LLAMA_DIR OUT
#
# GENEA_DIR: the GENEA 2023 layout (trn/ val/ tst/ with metadata.csv and main-agent/interloctr
# bvh/wav/tsv; data/genea.cpp checks it). LLAMA_DIR: a Llama checkpoint llanim reads (Hugging
# Face safetensors directory with config.json and tokenizer.model, a GGUF file, or a llama2.c
# .bin with TOKENIZER=...). OUT: caches, runs and tables.
#
# Every stage skips what is already done, so the command resumes where it stopped: prepare,
# embed-audio and embed-text keep resumable caches (an unchanged track is skipped), the sweep
# resumes unfinished runs from their last checkpoint, skips finished ones, and skips generating
# and evaluating a run when its sweep_done.json matches (README "llanim sweep"). Before anything
# it prints the time each stage will take on this machine: the corpus's frames and words are
# counted, the training rate is measured with `llanim bench train` on the profile's config, the
# other rates come from docs/performance.md ("GENEA-size rehearsal").
#
# Environment (all optional):
#   PROFILE=authors|tuned     configs/ablation.yaml (the authors' code) or configs/ablation_tuned.yaml
#   AUDIO_ENCODER=...         audio.encoder: builtin (default) or pase-npy:DIR (official PASE+ features)
#   FGD_CHECKPOINT=FILE       the official GENEA 2023 FGD autoencoder (fgd_autoencoder_30.bin); without
#                             it FGD is reported as null
#   TOKENIZER=FILE            the sentencepiece model when it is not beside the checkpoint
#   THREADS=N                 llanim --threads (default: the free cores)
#   SET="--set k=v ..."       config overrides for every stage (e.g. --set train.max_steps=3 for a
#                             smoke test; --set sweep.variants=[text])
#   ESTIMATE_ONLY=1           print the estimate and stop
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -ne 3 ]; then
  sed -n '2,28p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
fi
GENEA=$(realpath "$1")
LLAMA=$(realpath "$2")
OUT=$(realpath -m "$3")
PROFILE=${PROFILE:-authors}
case "$PROFILE" in
  authors) SWEEP_CONFIG=configs/ablation.yaml ;;
  tuned) SWEEP_CONFIG=configs/ablation_tuned.yaml ;;
  *) echo "paper.sh: PROFILE must be authors or tuned, not '$PROFILE'" >&2; exit 2 ;;
esac
for split in trn val; do
  [ -f "$GENEA/$split/metadata.csv" ] || { echo "paper.sh: $GENEA/$split/metadata.csv: missing (not a GENEA 2023 download?)" >&2; exit 1; }
done
[ -e "$LLAMA" ] || { echo "paper.sh: $LLAMA: missing" >&2; exit 1; }
[ -z "${FGD_CHECKPOINT:-}" ] || [ -f "$FGD_CHECKPOINT" ] || { echo "paper.sh: FGD_CHECKPOINT=$FGD_CHECKPOINT: missing" >&2; exit 1; }

bash scripts/setup.sh > /dev/null
bash scripts/build.sh > /dev/null
LLANIM=(build/llanim)
[ -n "${THREADS:-}" ] && LLANIM+=(--threads "$THREADS")
# shellcheck disable=SC2206  # SET is a list of options, meant to split
EXTRA=(${SET:-})
CACHE=$OUT/cache
mkdir -p "$OUT"
COMMON=(--config "$SWEEP_CONFIG" "${EXTRA[@]}")
[ -n "${AUDIO_ENCODER:-}" ] && COMMON+=(--set "audio.encoder=$AUDIO_ENCODER")
TOK=()
[ -n "${TOKENIZER:-}" ] && TOK=(--tokenizer "$TOKENIZER")

# ---- The estimate ----
frames() {  # frames of every BVH under $1 (the Frames: line of each header)
  find "$1" -name '*.bvh' -print0 2>/dev/null | xargs -0 -r grep -h -m1 '^Frames:' | awk '{s += $2} END {printf "%d", s}'
}
words() {  # words of every TSV under $1
  find "$1" -name '*.tsv' -print0 2>/dev/null | xargs -0 -r cat | awk -F'\t' '{n += split($3, w, " ")} END {printf "%d", n}'
}
TRN_FRAMES=$(frames "$GENEA/trn/main-agent/bvh")
ALL_FRAMES=$(frames "$GENEA")
VAL_FRAMES=$(frames "$GENEA/val/main-agent/bvh")
WORDS=$(words "$GENEA")
echo "paper.sh: $GENEA: $TRN_FRAMES trn frames of the main agent ($(echo "$TRN_FRAMES / 108000" | bc -l | xargs printf '%.1f') h), $ALL_FRAMES frames in all, $WORDS words"
echo "paper.sh: measuring the training rate of $SWEEP_CONFIG (llanim bench train, 2 steps) ..."
BENCH=$("${LLANIM[@]}" bench train --config "$SWEEP_CONFIG" "${EXTRA[@]}" --steps 2 --warmup 1 --processes 1 2>&1 || true)
FPS=$(echo "$BENCH" | awk '$1 == "training" && $3 == "frames/s" {v = $2} END {print v + 0}')
PRECISION=$(echo "$BENCH" | awk '$1 == "==" && $2 == "precision" {p = $3} END {print p}')
key() { build/llanim --log-level warn config "${COMMON[@]}" --get "$1"; }
EPOCHS=$(key train.epochs)
MAX_STEPS=$(key train.max_steps)
BATCH=$(key train.batch)
SEG=$(key model.seg_len)
VARIANTS=$(key sweep.variants | tr -cd ',' | wc -c)
VARIANTS=$((VARIANTS + 1))
awk -v trn="$TRN_FRAMES" -v all="$ALL_FRAMES" -v val="$VAL_FRAMES" -v words="$WORDS" -v fps="$FPS" -v epochs="$EPOCHS" \
    -v bf16="$([ "$PRECISION" = bf16-mixed ] && echo 1 || echo 0)" \
    -v max_steps="$MAX_STEPS" -v batch="$BATCH" -v seg="$SEG" -v variants="$VARIANTS" '
  function dur(s) { if (s < 120) return sprintf("%.0f s", s); if (s < 7200) return sprintf("%.0f min", s / 60);
                    if (s < 172800) return sprintf("%.1f h", s / 3600); return sprintf("%.1f days", s / 86400) }
  BEGIN {
    # Rates of docs/performance.md "GENEA-size rehearsal" (the full size, 2 threads of this idle
    # 2-core machine, 2026-12-24): prepare 46,000 BVH frames/s; embed-audio (built-in, 44.1 kHz)
    # 400x real time; Llama-2-7B word features 60 tokens/s in bf16-mixed, 18.8 in float32 (bench
    # llm --shape 7b), about 1.3 tokens per word; generation of a paper-size model 2,000 frames/s
    # in bf16-mixed (a third of that in float32) and evaluation (FGD, beat alignment with onsets
    # from 44.1 kHz audio) 5,000 frames/s.
    steps = epochs * trn / (batch * seg); if (max_steps > 0 && max_steps < steps) steps = max_steps
    t_train = fps > 0 ? variants * steps * batch * seg / fps : -1
    measured = fps > 0 ? sprintf("training at %.0f frames/s measured now", fps) : "training rate not measured"
    printf "paper.sh: estimate on this machine (%s; %s products):\n", measured, bf16 ? "bf16-mixed" : "float32"
    printf "  prepare        %s\n", dur(all / 46000)
    printf "  embed-audio    %s\n", dur(all / 30 / 400)
    printf "  embed-text     %s (Llama-2-7B; a smaller model is faster)\n", dur(words * 1.3 / (bf16 ? 60 : 18.8))
    if (t_train >= 0) printf "  training       %s (%d variants x %.0f steps of %d x %d frames)\n", dur(t_train), variants, steps, batch, seg
    printf "  generation     %s (val, every variant)\n", dur(variants * val / (bf16 ? 2000 : 650))
    printf "  evaluation     %s (val, every variant)\n", dur(variants * val / 5000)
  }'
[ -n "${ESTIMATE_ONLY:-}" ] && exit 0

# ---- The stages ----
run() { echo "paper.sh: $*"; "$@"; }
run "${LLANIM[@]}" prepare "${COMMON[@]}" --data "$GENEA" --out "$CACHE"
run "${LLANIM[@]}" embed-audio --quiet "${COMMON[@]}" --data "$GENEA" --out "$CACHE"
run "${LLANIM[@]}" embed-text "${COMMON[@]}" --model "$LLAMA" "${TOK[@]}" --data "$GENEA" --out "$CACHE"
SWEEP=("${COMMON[@]}" --set "data.root=$GENEA" --set "train.cache=$CACHE" --set model.audio_dim=0 --set model.text_dim=0)
[ -n "${FGD_CHECKPOINT:-}" ] && SWEEP+=(--set "evaluate.fgd_checkpoint=$(realpath "$FGD_CHECKPOINT")")
run "${LLANIM[@]}" sweep "${SWEEP[@]}" --out "$OUT/sweep"
echo "paper.sh: Table 1 in $OUT/sweep/table.{md,csv,tex}"
