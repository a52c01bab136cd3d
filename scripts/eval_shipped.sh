#!/usr/bin/env bash
# Evaluates the four shipped models on a synthetic test split of a seed no training run
# used (2026), raw sampler and the default guard, and copies the reports to docs/eval/.
# Usage: scripts/eval_shipped.sh [ROOMS (default 100)] [room types...]
# The numbers of the README's evaluation table come from this script's reports.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-100}
shift || true
rooms=("$@")
[ "${#rooms[@]}" -gt 0 ] || rooms=(bedroom livingroom diningroom library)
for room in "${rooms[@]}"; do
  data=data/eval2026-$room
  [ -f "$data/splits.csv" ] || build/cofs --threads 1 synth --room-type "$room" --rooms 1000 --seed 2026 --out "$data"
  # Raw sampler (the paper's), with NLL, behaviour tests and CAS (the small CPU classifier).
  build/cofs --threads 1 evaluate --model "models/$room.pt" --data "$data" --split test \
    --out "runs/eval-$room-raw" --max-rooms "$n" --refresh-modes token --max-retries 0 \
    --cas-preset cpu --timing-rooms 2 --overwrite
  # The default of `generate`: the plausibility guard with 32 retries (kDefaultGuardRetries).
  build/cofs --threads 1 evaluate --model "models/$room.pt" --data "$data" --split test \
    --out "runs/eval-$room-guard" --max-rooms "$n" --refresh-modes token --max-retries 32 \
    --no-cas --no-nll --timing-rooms 2 --overwrite
  mkdir -p "docs/eval/$room" "docs/eval/$room/guard"
  cp runs/eval-$room-raw/{report.md,report.json,renders_grid.png,class_histograms.png,attribute_histograms.png} "docs/eval/$room/"
  cp runs/eval-$room-guard/{report.md,report.json,renders_grid.png} "docs/eval/$room/guard/"
done
