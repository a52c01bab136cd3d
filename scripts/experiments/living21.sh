#!/usr/bin/env bash
# Session 21: a longer run for the living room. The shipped livingroom.pt (session 16: 3000
# steps from bedroom.pt's weights, wide11.sh) places dining chairs away from the dining
# table (raw: 119 of 200 test rooms have a dining, plain or dressing chair at no table;
# guarded with the chair-at-table tests it keeps 42 of the ground truth's 521 dining
# chairs: docs/quality.md, session 21). This continues it for 12000 steps on the same
# data and network: cosine rate from 2e-4, yaw noise at its final 1 bin throughout,
# prefix masking 0.5, ema 0.999, plausibility validation every 4 epochs.
# Usage: THREADS=1 scripts/experiments/living21.sh [--resume] [more cofs train options]
set -euo pipefail
cd "$(dirname "$0")/../.."
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml \
  --data data/livingroom --out "${OUT:-runs/livingroom-s21-long}" --max-steps "${STEPS:-12000}" \
  --init-from models/livingroom.pt \
  --set network.d_model=192 --set network.value_encoding_dims=192 --set network.d_ff=768 \
  --set network.n_heads=6 --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set training.lr=2.0e-4 --set training.lr_schedule=cosine \
  --set data.dequantize_angle_bins=1 --set data.dequantize_angle_bins_final=1 \
  --set training.mask_prefix_share=0.5 --set validation.every_epochs=4 \
  --set training.ema_decay=0.999 "$@"
