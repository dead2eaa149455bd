#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, clang 14, ASan + UBSan) and runs each for SECONDS
# (default 60) on a copy of its seed corpus and regression inputs, two at a time on two cores
# (FUZZ_JOBS to change). Fails when any target finds a crash, a leak, a timeout (> 10 s for one
# input) or runs out of memory (> 2048 MB); the input that did it is printed and kept in
# build/<preset>/fuzz-runs/<target>/ (fix the bug, then add the input to
# tests/fuzz/regressions/<target>/ so the ctest replay checks it in every build). New inputs the
# fuzzer found are left in build/<preset>/fuzz-runs/<target>/corpus/ (not committed).
# The seed is fixed (FUZZ_SEED, default 1): a CI run explores the same inputs as every other run
# of the same tree, so it goes red for a change, not for luck. FUZZ_SEED=0 draws a random seed
# (libFuzzer's own default): use that, and longer runs, to hunt for new bugs.
# Usage: tools/run-fuzz.sh [--preset fuzz|clang-asan] [SECONDS]
#   --preset fuzz (default): build/fuzz, only the fuzz targets and the libraries they need;
#   --preset clang-asan: the CI tree (everything, tests included; run-tests.sh builds it first).
set -euo pipefail
cd "$(dirname "$0")/.."
PRESET=fuzz
if [ "${1:-}" = "--preset" ]; then
  PRESET=$2
  shift 2
fi
SECONDS_EACH=${1:-60}
JOBS=${FUZZ_JOBS:-$(nproc)}
SEED=${FUZZ_SEED:-1}
BUILD=build/$PRESET
tools/setup-debian.sh >/dev/null

cmake --preset "$PRESET" -G Ninja >/dev/null
cmake --build --preset "$PRESET" --target fuzzers -j "$(nproc)"

RUNS=$BUILD/fuzz-runs
rm -rf "$RUNS"
mkdir -p "$RUNS"
targets=()
for dir in tests/fuzz/corpus/*/; do targets+=("$(basename "$dir")"); done

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

run_one() {
  local t=$1 out=$RUNS/$1
  mkdir -p "$out/corpus"
  cp tests/fuzz/corpus/"$t"/* "$out/corpus/"
  if [ -d tests/fuzz/regressions/"$t" ]; then cp tests/fuzz/regressions/"$t"/* "$out/corpus/"; fi
  if "$BUILD/tests/fuzz/fuzz_$t" -max_total_time="$SECONDS_EACH" -seed="$SEED" -timeout=10 \
    -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="$out/" "$out/corpus" \
    >"$out/log" 2>&1; then
    echo ok >"$out/status"
  else
    echo "failed (exit $?)" >"$out/status"
  fi
}

echo "== fuzzing ${#targets[@]} targets for ${SECONDS_EACH} s each, $JOBS at a time, seed $SEED"
running=0
for t in "${targets[@]}"; do
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$JOBS" ]; then
    wait -n
    running=$((running - 1))
  fi
done
wait

failed=0
printf '%-12s %-6s %10s %8s %8s %8s  %s\n' target status execs exec/s cov ft corpus
for t in "${targets[@]}"; do
  out=$RUNS/$t
  status=$(cat "$out/status" 2>/dev/null || echo "no status")
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$out/log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$out/log" | tail -1)
  last=$(grep -E '^#[0-9]+' "$out/log" | tail -1 || true)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  corp=$(sed -n 's/.* corp: \([^ ]*\).*/\1/p' <<<"$last")
  printf '%-12s %-6s %10s %8s %8s %8s  %s\n' "$t" "${status%% *}" "${execs:-?}" "${rate:-?}" \
    "${cov:-?}" "${ft:-?}" "${corp:-?}"
  if [ "$status" != ok ]; then failed=1; fi
done
if [ "$failed" -ne 0 ]; then
  for t in "${targets[@]}"; do
    out=$RUNS/$t
    if [ "$(cat "$out/status" 2>/dev/null)" != ok ]; then
      echo "== $t: $(cat "$out/status" 2>/dev/null); inputs: $(ls "$out" | grep -E '^(crash|leak|timeout|oom|slow-unit)-' | sed "s|^|$out/|" | tr '\n' ' ')"
      grep -v -E '^(#[0-9]+|INFO:|MS:|    NEW_FUNC)' "$out/log" | head -60
    fi
  done
  echo "fuzzing found a problem (logs in $RUNS/)" >&2
  exit 1
fi
echo "fuzzing: no crash in ${#targets[@]} targets"
