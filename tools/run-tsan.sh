#!/usr/bin/env bash
# ThreadSanitizer on the threaded code: configures the `tsan` preset (build/tsan, g++
# -fsanitize=thread, RelWithDebInfo), builds only the test executables of the areas that run
# threads (the cell loop with its Modbus server and GPIO threads, the Modbus and GPIO drivers, the
# frame sources incl. Aravis' GigE stream threads) plus tribors-cell, which they start, and runs
# them with TSAN_OPTIONS=halt_on_error=1 (from the test preset): the first data race fails its
# test. The offline `tribors` command the cell tests run for their fixtures (`detect`,
# `recording info`) runs no threads of the cell: it is the Release tree's (built here if it is
# not up to date), passed as TRIBORS_TEST_CLI, so this tree does not build the commands again.
# The systemd/packaging checks that share the `cell` label run no threads and are left out.
# Usage: tools/run-tsan.sh [extra ctest arguments]
# Called by tools/run-tests.sh; assumes tools/setup-debian.sh has run.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS=${JOBS:-$(nproc)}
LABELS='^(cell|modbus|gpio|replay|aravis)$'
BUILD=build/tsan

echo "== tsan (g++, -fsanitize=thread): test labels ${LABELS}"
cmake --preset release -G Ninja >/dev/null
cmake --build --preset release -j "$JOBS" --target tribors
cmake --preset tsan -G Ninja -DTRIBORS_TEST_CLI="$PWD/build/release/tools/tribors" >/dev/null
# The tests with those labels that are executables built here (a test named like its target);
# the rest are shell checks.
targets=$(cmake --build --preset tsan --target help | sed -n 's/^\([A-Za-z0-9_-]*\): .*/\1/p')
mapfile -t tests < <(ctest --test-dir "$BUILD" -N -L "$LABELS" --show-only=json-v1 |
  python3 -c 'import json, sys; print("\n".join(t["name"] for t in json.load(sys.stdin)["tests"]))' |
  grep -Fxf <(echo "$targets"))
if [ "${#tests[@]}" -eq 0 ]; then
  echo "run-tsan: no tests match ${LABELS}" >&2
  exit 1
fi
cmake --build --preset tsan -j "$JOBS" --target tribors-cell "${tests[@]}"
regex="^($(IFS='|'; echo "${tests[*]}"))\$"
ctest --preset tsan -R "$regex" -j "$((JOBS + 1))" "$@"  # + 1: cmake/TestScheduling.cmake
