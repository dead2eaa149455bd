#!/usr/bin/env bash
# Sets everything up on a fresh Debian 12 machine and runs all tests (CI runs exactly this):
#   1. release (g++): Release build, the whole ctest suite;
#   2. clang-asan (clang 14, AddressSanitizer + UndefinedBehaviorSanitizer, RelWithDebInfo, tests
#      on, benchmarks off, warnings are errors): the whole suite again (detect_leaks=1,
#      halt_on_error=1), then every libFuzzer target of tests/fuzz, built in the same tree, run for
#      FUZZ_SECONDS (default 15: with seed 1 the targets reach 97-100% of the coverage edges of a
#      30 s run, and 30 s runs 97-100% of those of a 60 s run, docs/build-and-ci.md) each (tools/run-fuzz.sh);
#   3. tsan (g++ 12, ThreadSanitizer): only what the threaded areas need (labels cell, modbus,
#      gpio, replay, aravis: the cell loop with its Modbus, GPIO and camera-recovery threads, the
#      drivers, Aravis' stream threads), their tests with halt_on_error=1 (tools/run-tsan.sh).
# Usage: tools/run-tests.sh [--quick]   (--quick: step 1 only)
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup-debian.sh
JOBS=$(nproc)
FUZZ_SECONDS=${FUZZ_SECONDS:-15}
begin=$SECONDS
step_start=$SECONDS
step() {
  echo "== $1"
  step_start=$SECONDS
}
done_step() { echo "== $1 took $((SECONDS - step_start)) s"; }

step "release (g++)"
cmake --preset release -G Ninja >/dev/null
cmake --build --preset release -j "$JOBS"
ctest --preset release -j "$((JOBS + 1))"  # + 1: cmake/TestScheduling.cmake
done_step release

if [ "${1:-}" = "--quick" ]; then exit 0; fi

step "clang-asan: clang 14, ASan + UBSan, the whole suite (warnings are errors)"
cmake --preset clang-asan -G Ninja >/dev/null
cmake --build --preset clang-asan -j "$JOBS"
ctest --preset clang-asan -j "$((JOBS + 1))"
done_step "clang-asan build and tests"

step "clang-asan: fuzz targets, ${FUZZ_SECONDS} s each"
tools/run-fuzz.sh --preset clang-asan "$FUZZ_SECONDS"
done_step "fuzzing"

step "tsan: g++, ThreadSanitizer, the tests of the threaded areas"
tools/run-tsan.sh
done_step "tsan build and tests"

echo "all tests passed in $((SECONDS - begin)) s"
