#!/usr/bin/env bash
# Session 12: fine-tune the shipped wide bedroom.pt with the decoder drawing each object's
# sizes and yaw before its position (network.attribute_order=size,angle,translation);
# otherwise session 11's fine-tune recipe (cosine, prefix masking 0.5) with the embedded
# config's rate 3e-4 (the decoder relearns: at 1e-4 the loss was 2.03 at step 1000, against
# 1.39 for the paper-order fine-tunes), 4000 steps, and a shorter weight average (ema 0.998:
# the start's weights, trained in the paper's order, keep 0.998^4000 = 0.03% of it at the
# end). Usage: attrorder12.sh [--resume]
set -euo pipefail
cd "$(dirname "$0")/../.."
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml --data data/bedroom \
  --out runs/bedroom-s12-attrorder --max-steps 4000 --init-from models/bedroom.pt \
  --set network.d_model=192 --set network.value_encoding_dims=192 --set network.d_ff=768 \
  --set network.n_heads=6 --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set network.attribute_order=size,angle,translation \
  --set training.lr_schedule=cosine --set training.lr=3.0e-4 --set training.warmup_steps=200 \
  --set data.dequantize_angle_bins=1 --set training.mask_prefix_share=0.5 \
  --set training.ema_decay=0.998 --set validation.every_epochs=8 \
  "$@"
