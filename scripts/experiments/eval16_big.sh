#!/usr/bin/env bash
# Session 16: eval11.sh on the 1000 test rooms of data/eval2026big-<room> (`cofs synth
# --room-type <room> --rooms 10000 --seed 2026 --out data/eval2026big-<room>`). The 100 test
# rooms of eval11.sh cannot measure the KL target: real rooms score a KL x1e3 of 48.9 +- 24.0
# against them (report.json ground_truth.kl_x1e3_sampling_floor), 2.4 +- 1.0 against these.
# Usage: scripts/experiments/eval16_big.sh <room> <model> <name> raw|guard
set -euo pipefail
cd "$(dirname "$0")/../.."
room=$1; model=$2; name=$3; mode=$4
if [ "$mode" = raw ]; then
  exec "${COFS:-build/cofs}" --threads 1 evaluate --model "$model" --data data/eval2026big-$room --split test \
    --refresh-modes token --max-retries 0 --no-cas --timing-rooms 0 \
    --out runs/eval-big-$room-$name-raw --overwrite
else
  exec "${COFS:-build/cofs}" --threads 1 evaluate --model "$model" --data data/eval2026big-$room --split test \
    --refresh-modes token --max-retries 32 --no-cas --no-nll --timing-rooms 0 \
    --out runs/eval-big-$room-$name-guard --overwrite
fi
