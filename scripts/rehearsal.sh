#!/usr/bin/env bash
# The GENEA-size rehearsal (docs/performance.md "GENEA-size rehearsal"): every stage of the
# paper's run on a synthetic corpus of GENEA 2023's shape, or a fraction of it, with the
# authors' profile at the paper's size, each stage timed with GNU time (wall clock, peak
# resident memory) and the disk it wrote measured:
#
#   scripts/rehearsal.sh FRACTION OUT     e.g. scripts/rehearsal.sh 0.125 /work/rehearsal/f0.125
#
# Stages: synth --genea-size FRACTION; prepare; embed-audio (built-in encoder); make-tiny-llm and
# embed-text (a tiny Llama: the 7B's cost is projected from `llanim bench llm`); train
# (configs/llanimation_concat.yaml, feature sizes from the caches) for TRAIN_STEPS steps with a
# validation over the whole val split after VAL_AFTER steps and a checkpoint at the stop; a
# resume for RESUME_STEPS more; generate val and tst; evaluate val (tst has no main-agent motion,
# as in GENEA 2023). Results: OUT/rehearsal.tsv (stage, wall s, CPU s, peak RSS MB, disk MB) and
# a Markdown table on stdout. CPU seconds (user + system) are the figure to compare between sizes
# on a shared machine: the wall time moves with what else runs, the CPU time much less.
# Environment: THREADS (default 2), TRAIN_STEPS (3), VAL_AFTER (2), RESUME_STEPS (1), LLANIM (the
# binary, default build/llanim; a copy keeps a long rehearsal apart from rebuilds). Needs GNU
# time (`apt-get install time`) and the build (scripts/build.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 2 ]; then
  echo "usage: scripts/rehearsal.sh FRACTION OUT" >&2
  exit 2
fi
FRACTION=$1
OUT=$(realpath -m "$2")
THREADS=${THREADS:-2}
TRAIN_STEPS=${TRAIN_STEPS:-3}
VAL_AFTER=${VAL_AFTER:-2}
RESUME_STEPS=${RESUME_STEPS:-1}
LLANIM=$(realpath "${LLANIM:-build/llanim}")
[ -x "$LLANIM" ] || { echo "rehearsal: build/llanim missing (run scripts/build.sh)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "rehearsal: GNU time missing (apt-get install time)" >&2; exit 1; }
mkdir -p "$OUT"
CORPUS=$OUT/corpus CACHE=$OUT/cache TINY=$OUT/tiny RUN=$OUT/run
TABLE=$OUT/rehearsal.tsv
[ -f "$TABLE" ] || printf 'stage\twall_s\tcpu_s\tpeak_rss_mb\tdisk_mb\n' > "$TABLE"

bytes() { { du -sb "$@" 2>/dev/null || true; } | awk '{s += $1} END {printf "%.0f\n", s}'; }

# stage NAME DIRS... -- COMMAND...: runs COMMAND under GNU time, appends a row.
stage() {
  local name=$1
  shift
  local dirs=()
  while [ "$1" != "--" ]; do dirs+=("$1"); shift; done
  shift
  if grep -q "^$name	" "$TABLE"; then
    echo "rehearsal: $name already measured (delete its row in $TABLE to measure again)"
    return
  fi
  local before after
  before=$(bytes "${dirs[@]}")
  echo "rehearsal: $name: $*"
  /usr/bin/time -f '%e %U %S %M' -o "$OUT/.time" "$@" > "$OUT/$name.log" 2>&1 || {
    echo "rehearsal: $name failed; see $OUT/$name.log" >&2
    tail -5 "$OUT/$name.log" >&2
    exit 1
  }
  after=$(bytes "${dirs[@]}")
  read -r wall user sys rss < "$OUT/.time"
  printf '%s\t%s\t%.1f\t%.0f\t%.0f\n' "$name" "$wall" "$(echo "$user + $sys" | bc -l)" "$(echo "$rss / 1024" | bc -l)" \
    "$(echo "($after - $before) / 1048576" | bc -l)" >> "$TABLE"
}

T="$LLANIM --threads $THREADS"
PAPER=configs/llanimation_concat.yaml
SIZES="--set model.audio_dim=0 --set model.text_dim=0"
stage synth "$CORPUS" -- $T synth --out "$CORPUS" --genea-size "$FRACTION"
stage prepare "$CACHE" -- $T prepare --config $PAPER --data "$CORPUS" --out "$CACHE"
stage embed-audio "$CACHE" -- $T embed-audio --quiet --config $PAPER --data "$CORPUS" --out "$CACHE"
stage make-tiny-llm "$TINY" -- $T make-tiny-llm --data "$CORPUS" --out "$TINY"
stage embed-text "$CACHE" -- $T embed-text --config $PAPER --model "$TINY" --data "$CORPUS" --out "$CACHE"
stage train "$RUN" -- $T train --quiet --config $PAPER --cache "$CACHE" --out "$RUN" $SIZES \
  --set train.val_every_steps="$VAL_AFTER" --set train.select=last --stop-after-steps "$TRAIN_STEPS"
stage resume "$RUN" -- $T train --quiet --resume "$RUN" --stop-after-steps "$RESUME_STEPS"
stage generate-val "$RUN" -- $T generate --run "$RUN" --split val --checkpoint last --out "$RUN/generated/val"
stage generate-tst "$RUN" -- $T generate --run "$RUN" --split tst --checkpoint last --out "$RUN/generated/tst"
FGD=()
ASSETS=${LLANIM_ASSETS:-$(realpath -m ../shared/assets)}
[ -f "$ASSETS/genea2023/fgd_autoencoder_30.bin" ] && FGD=(--fgd-checkpoint "$ASSETS/genea2023/fgd_autoencoder_30.bin")
stage evaluate "$RUN" -- $T evaluate --config $PAPER --real "$CORPUS/val/main-agent/bvh" \
  --generated "$RUN/generated/val" --audio "$CORPUS/val/main-agent/wav" --manifest "$CORPUS/manifest.json" \
  "${FGD[@]}" --out "$RUN/eval"

echo
echo "| stage (fraction $FRACTION) | wall | CPU | peak RSS | disk written |"
echo "|---|---:|---:|---:|---:|"
tail -n +2 "$TABLE" | awk -F'\t' '{printf "| %s | %.1f s | %.1f s | %.2f GB | %.2f GB |\n", $1, $2, $3, $4 / 1024, $5 / 1024}'
