#!/usr/bin/env bash
# Session 15: session 14's grid recipe (grid14_scratch.sh: the shipped bedroom's 20000-step
# from-scratch recipe with occupancy and translation_grid=32) with the sizes and the yaw
# drawn before the position (network.attribute_order=size,angle,translation) and the
# footprint fit (network.translation_fit=true: each cell's tx / tz logit gets
# fit_scale * log(share of the object's own footprint on free floor there);
# model/occupancy.h footprint_fit). Compare with runs/bedroom-s14-grid/train_log.jsonl
# and models/bedroom.train_log.jsonl at equal steps.
# Usage: THREADS=2 fit15_scratch.sh [--resume]
set -euo pipefail
OUT="${OUT:-runs/bedroom-s15-fit}" exec "$(dirname "$0")/grid14_scratch.sh" \
  --set network.attribute_order=size,angle,translation --set network.translation_fit=true "$@"
