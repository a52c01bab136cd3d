#!/usr/bin/env bash
# The test command of the README, and what CI runs (.ci/run). On a fresh Debian bookworm
# machine it does all the set-up itself:
#   1. scripts/setup.sh: Debian packages (idempotent) and the Release build in build/;
#      then every tracked C++ file must be clang-formatted (scripts/check_format.sh)
#   2. the whole test suite (ctest; slow tests included, label "slow"), then the editor's
#      end-to-end test in a real browser (tests/serve/e2e: chromium + playwright-core)
#   3. the tests of every part that reads outside input (label "input") built with
#      clang ASan + UBSan in build-asan/ (torch-free library: npz/npy, dataset_stats,
#      split CSV, scene JSON, condition JSON, floor plans, renders, glTF)
#   4. each libFuzzer target for a bounded time (scripts/fuzz.sh, COFS_FUZZ_SECONDS, default 30)
# Usage: scripts/test.sh [--quick]   (--quick: step 2 without slow tests, no 3 and 4)
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
[ "${1:-}" = "--quick" ] && quick=1
jobs="$(nproc)"

scripts/setup.sh
echo "=== formatting (clang-format-14, .clang-format)" >&2
scripts/check_format.sh
echo "=== test suite (build/)" >&2
if [ "$quick" -eq 1 ]; then
  (cd build && ctest --output-on-failure -j "$jobs" -LE slow)
  exit 0
fi
(cd build && ctest --output-on-failure -j "$jobs")
echo "=== editor end to end (chromium, tests/serve/e2e)" >&2
timeout 600 node tests/serve/e2e/e2e.mjs

echo "=== sanitized tests (build-asan/: clang-14 ASan + UBSan, label input)" >&2
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCOFS_SANITIZE=ON \
  -DCOFS_WITH_TORCH=OFF -DCOFS_BENCH=OFF -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null
cmake --build build-asan -j "$jobs"
(cd build-asan && ASAN_OPTIONS="detect_leaks=1:abort_on_error=1" UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1" \
  ctest --output-on-failure -j "$jobs" -L input)

echo "=== fuzzers (${COFS_FUZZ_SECONDS:-30} s each)" >&2
scripts/fuzz.sh "${COFS_FUZZ_SECONDS:-30}"
echo "scripts/test.sh: all passed" >&2
