#!/usr/bin/env bash
# Session 26: the footprint-fit term in the paper's order. Session 25's fitft25.sh gave the
# grid the object's own footprint, which needs size and angle drawn before translation, and
# that order cost more than the fit gave. Of the shipped bedroom model's raw collisions, the
# most common pair is a double bed over a nightstand drawn before it (37 of 52 bed /
# nightstand pairs in 300 raw layouts): the bed's class is known when its tx is drawn. With
# network.translation_fit_footprint=class every cell's tx / tz logit gets minus the area (in
# 0.05 m^2) that a small footprint of the class (5th-percentile half sizes, at the better
# quarter turn) would cover of occupied or off floor there, weighted per decoder state
# (fit_scale exp(fit_gate(h)), starting at 1). gridft24.sh's recipe otherwise, from the
# shipped model (--init-from copies every tensor; fit_scale and fit_gate start fresh).
# Usage: THREADS=1 [OUT=runs/...] [STEPS=5000] [INIT=start.pt] classfit26.sh <room> [--resume] [more options]
set -euo pipefail
cd "$(dirname "$0")/../.."
room="$1"; shift
exec env STEPS="${STEPS:-5000}" OUT="${OUT:-runs/$room-s26-classfit}" \
  scripts/experiments/gridft24.sh "$room" \
  --set network.translation_fit=true --set network.translation_fit_footprint=class "$@"
