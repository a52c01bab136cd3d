#!/usr/bin/env bash
# Session 25: session 15's footprint-fit term (network.translation_fit=true: each grid cell's
# tx / tz logit gets fit_scale * log(fit), fit = the share of the object's own footprint that
# lies on free floor with its centre at the cell) added by a fine-tune to the shipped bedroom
# grid model (models/bedroom.pt since session 24, gridft24.sh). The fit needs the object's
# sizes and yaw before its position: attribute_order=size,angle,translation. Every tensor is
# copied but fit_scale (starts at 1). Otherwise gridft24.sh's recipe (cosine from 3e-4, yaw
# noise 1 bin, prefix masking 0.5, ema 0.999).
# Usage: THREADS=1 [OUT=runs/...] [STEPS=5000] [INIT=start.pt] fitft25.sh <room> [--resume] [more]
set -euo pipefail
cd "$(dirname "$0")/../.."
room="$1"; shift
OUT="${OUT:-runs/$room-s25-fitft}" STEPS="${STEPS:-5000}" \
  exec scripts/experiments/gridft24.sh "$room" \
  --set network.attribute_order=size,angle,translation --set network.translation_fit=true "$@"
