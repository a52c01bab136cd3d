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
cd "$(dirname "$0")/../.."
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml --data data/bedroom \
  --out runs/bedroom-s15-fit --max-steps 20000 --set network.d_model=192 \
  --set network.value_encoding_dims=192 --set network.d_ff=768 --set network.n_heads=6 \
  --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set network.occupancy=true --set network.translation_grid=32 \
  --set network.attribute_order=size,angle,translation --set network.translation_fit=true \
  --set training.lr_schedule=cosine --set data.dequantize_anneal_start=10000 \
  --set data.dequantize_anneal_steps=6000 --set data.dequantize_angle_bins_final=1 \
  --set training.mask_prefix_share=0.5 --set validation.every_epochs=4 \
  --set training.workers=2 "$@"
