#!/usr/bin/env bash
# The whole test suite (ctest: GoogleTest, the CLI contract, the layers) built with
# AddressSanitizer and UBSan, float-cast-overflow included (preset asan, in build/asan).
# The first report stops the test that made it, which then fails (UBSan does not
# recover: -fno-sanitize-recover=all). Leak detection is off: Mesa's GL driver
# (llvmpipe) keeps allocations to the end of the process, which LeakSanitizer reports
# from frames it cannot name; the fuzzers (scripts/fuzz.sh) check the readers for leaks.
# Usage: scripts/sanitize.sh   (JOBS=N for N build and test jobs; `make asan` runs it)
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
jobs=${JOBS:-$(nproc 2>/dev/null || echo 2)}
cmake --preset asan -DRIVULET_WERROR="$([ -n "${CI:-}" ] && echo ON || echo OFF)" >/dev/null
cmake --build build/asan -j "$jobs"
export ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
cd build/asan && ctest --output-on-failure -j "$jobs" --timeout 1200
