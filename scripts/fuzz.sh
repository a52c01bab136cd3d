#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/*_fuzz.cpp -> fuzz_<name>, clang-14 with ASan +
# UBSan) and runs every fuzz_* target found for a bounded time from its committed seed
# corpus fuzz/corpus/<name>/ (read only; new inputs go to a scratch corpus in the build
# folder). Exits non-zero if any target crashes; the crashing input is kept as
# <build>/fuzz-artifacts/<name>-crash-* (rerun: <build>/fuzz/fuzz_<name> <file>).
#
# Usage: scripts/fuzz.sh [seconds-per-fuzzer]     (default 30)
# Env:   COFS_FUZZ_BUILD (default build-fuzz), COFS_FUZZ_JOBS (build -j, default 2),
#        COFS_FUZZ_RUNS (stop each target after this many executions, within the time
#        bound; e.g. COFS_FUZZ_RUNS=1000000 scripts/fuzz.sh 3600 for a deep run),
#        COFS_FUZZ_KEEP=1 (after the runs, merge what each target's scratch corpus adds to
#        coverage into the committed corpus fuzz/corpus/<name>/, minimised: libFuzzer -merge=1),
#        COFS_FUZZ_RSS_MB (RSS and single-allocation limit per target, default 2048: above the
#        parsers' 256 MiB caps and their float conversions, so a memory bomb is a crash)
set -euo pipefail
cd "$(dirname "$0")/.."

secs="${1:-30}"
build="${COFS_FUZZ_BUILD:-build-fuzz}"
jobs="${COFS_FUZZ_JOBS:-2}"
runs="${COFS_FUZZ_RUNS:--1}"
rss="${COFS_FUZZ_RSS_MB:-2048}"
case "$secs" in ''|*[!0-9]*) echo "fuzz.sh: seconds must be a whole number, got '$secs'" >&2; exit 2;; esac
case "$runs" in -1) ;; ''|*[!0-9]*) echo "fuzz.sh: COFS_FUZZ_RUNS must be a whole number, got '$runs'" >&2; exit 2;; esac
case "$rss" in ''|*[!0-9]*) echo "fuzz.sh: COFS_FUZZ_RSS_MB must be a whole number, got '$rss'" >&2; exit 2;; esac

cmake -S . -B "$build" -G Ninja -DCOFS_FUZZ=ON -DCOFS_WITH_TORCH=OFF -DCOFS_TESTS=OFF \
  -DCOFS_BENCH=OFF -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >/dev/null
targets=()
for src in fuzz/*_fuzz.cpp; do
  name="$(basename "$src" _fuzz.cpp)"
  targets+=("fuzz_$name")
done
if [ "${#targets[@]}" -eq 0 ]; then
  echo "fuzz.sh: no fuzz/*_fuzz.cpp targets" >&2
  exit 2
fi
cmake --build "$build" -j "$jobs" --target "${targets[@]}"

# UBSan reports must stop the run (the build does not use -fno-sanitize-recover).
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:${UBSAN_OPTIONS:-}"
export ASAN_OPTIONS="detect_leaks=1:${ASAN_OPTIONS:-}"

mkdir -p "$build/fuzz-artifacts"
failed=()
for exe in "$build"/fuzz/fuzz_*; do
  [ -x "$exe" ] && [ -f "$exe" ] || continue
  name="$(basename "$exe")"
  name="${name#fuzz_}"
  work="$build/fuzz-corpus/$name"
  mkdir -p "$work"
  seeds=()
  [ -d "fuzz/corpus/$name" ] && seeds+=("fuzz/corpus/$name")
  echo "=== fuzz_$name: ${secs}s (seeds: ${seeds[*]:-none})" >&2
  if ! "$exe" -max_total_time="$secs" -runs="$runs" -timeout=10 -rss_limit_mb="$rss" -malloc_limit_mb="$rss" -print_final_stats=1 \
       -artifact_prefix="$build/fuzz-artifacts/$name-" "$work" "${seeds[@]}" \
       >"$build/fuzz-artifacts/$name.log" 2>&1; then
    echo "fuzz_$name: FAILED (log: $build/fuzz-artifacts/$name.log)" >&2
    tail -n 40 "$build/fuzz-artifacts/$name.log" >&2
    failed+=("$name")
  else
    grep -E "stat::number_of_executed_units|stat::new_units_added" "$build/fuzz-artifacts/$name.log" \
      | sed "s/^/fuzz_$name: /" >&2 || true
    if [ "${COFS_FUZZ_KEEP:-0}" = "1" ]; then
      mkdir -p "fuzz/corpus/$name"
      before=$(find "fuzz/corpus/$name" -type f | wc -l)
      "$exe" -merge=1 -timeout=10 -rss_limit_mb="$rss" "fuzz/corpus/$name" "$work" >"$build/fuzz-artifacts/$name.merge.log" 2>&1
      echo "fuzz_$name: kept $(( $(find "fuzz/corpus/$name" -type f | wc -l) - before )) new input(s) in fuzz/corpus/$name" >&2
    fi
  fi
done

if [ "${#failed[@]}" -gt 0 ]; then
  echo "fuzz.sh: crashes in: ${failed[*]}" >&2
  exit 1
fi
echo "fuzz.sh: all fuzzers ran ${secs}s without a crash" >&2
