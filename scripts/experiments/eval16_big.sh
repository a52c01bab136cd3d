#!/usr/bin/env bash
# Session 16: eval11.sh on the 1000 test rooms of data/eval2026big-<room> (`cofs synth
# --room-type <room> --rooms 10000 --seed 2026 --out data/eval2026big-<room>`). The 100 test
# rooms of eval11.sh cannot measure the KL target: real rooms score a KL x1e3 of 48.9 +- 24.0
# against them (report.json ground_truth.kl_x1e3_sampling_floor), 2.4 +- 1.0 against these.
# Session 29: SHARDS=N runs the evaluation as N one-thread `--shard I/N` processes side by side
# and merges them (`--merge`) into the same folder an unsharded run writes: a guarded living
# or dining evaluation takes 46-49 min on one thread. Extra arguments go to every `evaluate`.
# Usage: [COFS=bin] [SHARDS=N] scripts/experiments/eval16_big.sh <room> <model> <name> raw|guard [evaluate options]
set -euo pipefail
cd "$(dirname "$0")/../.."
room=$1; model=$2; name=$3; mode=$4; shift 4
cofs="${COFS:-build/cofs}"
if [ "$mode" = raw ]; then
  opts=(--refresh-modes token --max-retries 0 --no-cas --timing-rooms 0)
else
  opts=(--refresh-modes token --max-retries 32 --no-cas --no-nll --timing-rooms 0)
fi
out=runs/eval-big-$room-$name-$mode
common=(--model "$model" --data "data/eval2026big-$room" --split test "${opts[@]}" "$@")
shards="${SHARDS:-1}"
if [ "$shards" -le 1 ]; then
  exec "$cofs" --threads 1 evaluate "${common[@]}" --out "$out" --overwrite
fi
pids=()
dirs=()
for ((i = 0; i < shards; ++i)); do
  d="$out-shard${i}of$shards"
  dirs+=("$d")
  "$cofs" --threads 1 evaluate "${common[@]}" --shard "$i/$shards" --out "$d" --overwrite \
    > "$d.log" 2>&1 &
  pids+=($!)
done
for p in "${pids[@]}"; do wait "$p"; done  # set -e: a failed shard stops the merge
exec "$cofs" --threads 1 evaluate "${common[@]}" --merge "${dirs[@]}" --out "$out" --overwrite
