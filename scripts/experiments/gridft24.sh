#!/usr/bin/env bash
# Session 24: the spatial translation head (network.translation_grid=32, with the occupancy
# input it reads; session 14) added to a shipped model by a fine-tune instead of a 20000-step
# run from scratch (which no session could finish). The shipped wide network's weights are
# copied (--init-from); the occupancy CNN (last layer zero) and the grid head start fresh.
# The yaw noise is at its final 1 bin throughout (the shipped models are past the annealing),
# cosine rate from 3e-4 with the default warm-up, prefix masking 0.5, ema 0.999, validation's
# sampled plausibility every 4 epochs.
# The shipped bedroom.pt of session 24 is this run from session 9's bedroom.pt; to repeat it now
# that models/bedroom.pt is its result: git show 60ceda1:models/bedroom.pt > runs/bedroom-s9.pt
# and INIT=runs/bedroom-s9.pt.
# Usage: THREADS=1 [OUT=runs/...] [STEPS=3000] [INIT=start.pt] gridft24.sh <room> [--resume] [more options]
set -euo pipefail
cd "$(dirname "$0")/../.."
room="$1"; shift
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml \
  --data "data/$room" --out "${OUT:-runs/$room-s24-gridft}" --max-steps "${STEPS:-3000}" \
  --init-from "${INIT:-models/$room.pt}" \
  --set network.d_model=192 --set network.value_encoding_dims=192 --set network.d_ff=768 \
  --set network.n_heads=6 --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set network.occupancy=true --set network.translation_grid=32 \
  --set training.lr=3.0e-4 --set training.lr_schedule=cosine \
  --set data.dequantize_angle_bins=1 --set data.dequantize_angle_bins_final=1 \
  --set training.mask_prefix_share=0.5 --set validation.every_epochs=4 \
  --set training.ema_decay=0.999 "$@"
