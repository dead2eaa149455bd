#!/usr/bin/env bash
# Sets everything up on a fresh Debian 12 machine and runs all tests: a Release build (g++) with
# every test, then the whole suite again under AddressSanitizer + UndefinedBehaviorSanitizer,
# then a clang-14 build to keep both compilers warning-free.
# Usage: tools/run-tests.sh [--quick]   (--quick: Release build and tests only)
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup-debian.sh
JOBS=$(nproc)

echo "== release (g++)"
cmake --preset release -G Ninja >/dev/null
cmake --build --preset release -j "$JOBS"
ctest --preset release -j "$JOBS"

if [ "${1:-}" = "--quick" ]; then exit 0; fi

echo "== asan + ubsan (g++)"
cmake --preset asan -G Ninja >/dev/null
cmake --build --preset asan -j "$JOBS"
ctest --preset asan -j "$JOBS"

echo "== clang 14 build (warnings are errors)"
cmake --preset clang -G Ninja -DTRIBORS_BUILD_TESTS=ON >/dev/null
cmake --build --preset clang -j "$JOBS"
echo "all tests passed"
