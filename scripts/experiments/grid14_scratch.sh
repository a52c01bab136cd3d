#!/usr/bin/env bash
# Session 14: the shipped wide bedroom.pt's from-scratch recipe (session 7's command in
# models/README.md: 20000 steps, cosine, yaw noise 8 bins annealed to 1 from step 10000 to
# 16000, prefix masking 0.5) with the occupancy input and the spatial translation head
# (network.translation_grid=32: tx and tz over the cells of a 32 x 32 grid read from the
# occupancy raster; model/translation_grid.h), two workers. Controls at equal steps: the
# shipped model's log models/bedroom.train_log.jsonl and session 13's occupancy-only run
# runs/bedroom-s13-occupancy-scratch/train_log.jsonl.
# Usage: THREADS=2 [OUT=runs/...] grid14_scratch.sh [--resume] [more cofs train options]
set -euo pipefail
cd "$(dirname "$0")/../.."
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml --data data/bedroom \
  --out "${OUT:-runs/bedroom-s14-grid}" --max-steps 20000 --set network.d_model=192 \
  --set network.value_encoding_dims=192 --set network.d_ff=768 --set network.n_heads=6 \
  --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set network.occupancy=true --set network.translation_grid=32 \
  --set training.lr_schedule=cosine --set data.dequantize_anneal_start=10000 \
  --set data.dequantize_anneal_steps=6000 --set data.dequantize_angle_bins_final=1 \
  --set training.mask_prefix_share=0.5 --set validation.every_epochs=4 \
  --set training.workers=2 "$@"
