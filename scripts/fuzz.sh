#!/usr/bin/env bash
# Fuzzes llanim's readers (fuzz/README.md): builds the libFuzzer targets of fuzz/ with clang,
# AddressSanitizer and UndefinedBehaviorSanitizer into build-fuzz/, then
#   scripts/fuzz.sh [SECONDS] [TARGET...]   fuzzes each target for SECONDS (default 60),
#                                            $FUZZ_JOBS at a time (default 2), and prints execs/s
#                                            and total execs per target;
#   scripts/fuzz.sh --regress [TARGET...]   replays the kept corpora fuzz/corpus/<target>/ once
#                                            (what the tests run).
# New inputs that reach new code are merged into fuzz/corpus/<target>/ (commit them: they are the
# regression inputs). A crash, leak or sanitizer report leaves the input in
# build-fuzz/findings/<target>/ and makes the script exit non-zero.
set -euo pipefail
cd "$(dirname "$0")/.."
ALL=(bvh tsv metadata config npy safetensors gguf llama2c torch_pickle wav study)

mode=fuzz
seconds=60
if [ "${1:-}" = "--regress" ]; then mode=regress; shift; fi
if [ "$mode" = fuzz ] && [[ "${1:-}" =~ ^[0-9]+$ ]]; then seconds=$1; shift; fi
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${ALL[@]}")

bash scripts/setup.sh
BUILD=build-fuzz
if [ ! -f "$BUILD/build.ninja" ]; then
  cmake -S fuzz -B "$BUILD" -G Ninja -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ > "$BUILD.configure.log" 2>&1 ||
    { cat "$BUILD.configure.log"; exit 1; }
  rm -f "$BUILD.configure.log"
fi
ninja -C "$BUILD" -j2 $(printf 'fuzz_%s ' "${targets[@]}") | grep -v "^\[" || true
ninja -C "$BUILD" -j2 $(printf 'fuzz_%s ' "${targets[@]}") > /dev/null

# The leak suppressions (LibTorch's one-off allocations) and the other runtime defaults are compiled
# into every target (apps/sanitizer_options.cpp); a malformed input may ask for a huge buffer,
# which the readers must refuse rather than the allocator abort on.
export ASAN_OPTIONS=${ASAN_OPTIONS:-allocator_may_return_null=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-print_suppressions=0}
export OMP_NUM_THREADS=1

status=0
if [ "$mode" = regress ]; then
  for t in "${targets[@]}"; do
    dir=fuzz/corpus/$t
    n=$(find "$dir" -type f 2>/dev/null | wc -l)
    if ! "./$BUILD/fuzz_$t" -runs=0 -rss_limit_mb=2048 -timeout=20 "$dir" > "$BUILD/regress-$t.log" 2>&1; then
      echo "fuzz regress: $t FAILED on its corpus ($n inputs); see $BUILD/regress-$t.log"
      tail -30 "$BUILD/regress-$t.log"
      status=1
    else
      echo "fuzz regress: $t: $n inputs, no finding"
    fi
  done
  exit $status
fi

run_one() {
  local t=$1
  mkdir -p "$BUILD/corpus/$t" "$BUILD/findings/$t" "fuzz/corpus/$t"
  "./$BUILD/fuzz_$t" -max_total_time="$seconds" -print_final_stats=1 -rss_limit_mb=2048 -timeout=20 \
    -max_len=65536 -artifact_prefix="$BUILD/findings/$t/" "$BUILD/corpus/$t" "fuzz/corpus/$t" \
    > "$BUILD/fuzz-$t.log" 2>&1
}
pids=()
for t in "${targets[@]}"; do
  run_one "$t" &
  pids+=("$!:$t")
  if [ ${#pids[@]} -ge "${FUZZ_JOBS:-2}" ]; then
    for p in "${pids[@]}"; do wait "${p%%:*}" || true; done
    pids=()
  fi
done
for p in "${pids[@]}"; do wait "${p%%:*}" || true; done

printf '%-14s %12s %14s  %s\n' target "execs/s" "total execs" result
for t in "${targets[@]}"; do
  log=$BUILD/fuzz-$t.log
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo 0)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$' || echo 0)
  found=$(find "$BUILD/findings/$t" -type f | wc -l)
  result="no finding"
  if [ "$found" -gt 0 ]; then result="$found finding(s) in $BUILD/findings/$t (see $log)"; status=1; fi
  printf '%-14s %12s %14s  %s\n' "$t" "$rate" "$execs" "$result"
  # Keep the inputs that reach new code as regression inputs.
  "./$BUILD/fuzz_$t" -merge=1 -rss_limit_mb=2048 -timeout=20 "fuzz/corpus/$t" "$BUILD/corpus/$t" > "$BUILD/merge-$t.log" 2>&1 || true
done
exit $status
