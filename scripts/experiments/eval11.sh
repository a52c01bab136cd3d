#!/usr/bin/env bash
# Session 11: raw or guarded evaluation of a checkpoint on the 100 seed-2026 test rooms.
# Usage: scripts/experiments/eval11.sh <room> <model> <name> raw|guard
set -euo pipefail
cd "$(dirname "$0")/../.."
room=$1; model=$2; name=$3; mode=$4
if [ "$mode" = raw ]; then
  exec "${COFS:-build/cofs}" --threads 1 evaluate --model "$model" --data data/eval2026-$room --split test \
    --max-rooms 100 --refresh-modes token --max-retries 0 --no-cas --timing-rooms 0 \
    --out runs/eval-$room-$name-raw --overwrite
else
  exec "${COFS:-build/cofs}" --threads 1 evaluate --model "$model" --data data/eval2026-$room --split test \
    --max-rooms 100 --refresh-modes token --max-retries 32 --no-cas --no-nll --timing-rooms 0 \
    --out runs/eval-$room-$name-guard --overwrite
fi
