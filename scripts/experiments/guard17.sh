#!/usr/bin/env bash
# Session 17: the default guard (32 retries) of a shipped model on the 100 seed-2026 test
# rooms, as scripts/eval_shipped.sh's guard step, into runs/eval-<room>-<name>; extra
# options go to `cofs evaluate` (--exact-retries: session 17's runs/eval-<room>-guard17,
# the retries before the change; none: runs/eval-<room>-guard17fast, the default).
# Usage: scripts/experiments/guard17.sh <room> <name> [evaluate options]
set -euo pipefail
cd "$(dirname "$0")/../.."
room=$1; name=$2; shift 2
exec "${COFS:-build/cofs}" --threads 1 evaluate --model "models/$room.pt" --data data/eval2026-$room \
  --split test --out "runs/eval-$room-$name" --max-rooms 100 --refresh-modes token --max-retries 32 \
  --no-cas --no-nll --timing-rooms 2 --overwrite "$@"
