#!/usr/bin/env bash
# Session 13: fine-tune the shipped wide bedroom.pt with the occupancy input
# (network.occupancy=true, model/occupancy.h: a CNN feature of the floor, the footprints
# drawn so far and C's fixed footprints, added to every decoder position of the next
# object; its last layer starts at zero, so step 0 is the shipped model). The paper's
# attribute order; session 12's fine-tune recipe (lr 3e-4 for the fresh CNN, warm-up 200,
# cosine, 1-bin yaw noise, prefix masking 0.5, ema 0.998), 4000 steps. Its controls, the
# paper-order fine-tunes of sessions 9 and 11 without it, kept the raw collisions at
# 54-56% (docs/quality.md). Usage: occupancy13.sh [--resume] [--set ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml --data data/bedroom \
  --out runs/bedroom-s13-occupancy --max-steps 4000 --init-from models/bedroom.pt \
  --set network.d_model=192 --set network.value_encoding_dims=192 --set network.d_ff=768 \
  --set network.n_heads=6 --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set network.occupancy=true \
  --set training.lr_schedule=cosine --set training.lr=3.0e-4 --set training.warmup_steps=200 \
  --set data.dequantize_angle_bins=1 --set training.mask_prefix_share=0.5 \
  --set training.ema_decay=0.998 --set validation.every_epochs=8 \
  "$@"
