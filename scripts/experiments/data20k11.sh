#!/usr/bin/env bash
# Session 11: fine-tune the shipped wide bedroom.pt on 20000 fresh synthetic rooms (seed 3;
# data/bedroom-20k from `cofs synth --room-type bedroom --rooms 20000 --seed 3`), otherwise
# session 9 fine-tune recipe (ema 0.999, lr 1e-4, cosine), 1500 steps. Usage: data20k11.sh [--resume]
set -euo pipefail
cd "$(dirname "$0")/../.."
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml --data data/bedroom-20k \
  --out runs/bedroom-s11-20k --max-steps 1500 --init-from models/bedroom.pt \
  --set network.d_model=192 --set network.value_encoding_dims=192 --set network.d_ff=768 \
  --set network.n_heads=6 --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set training.lr_schedule=cosine --set training.lr=1.0e-4 --set training.warmup_steps=200 \
  --set data.dequantize_angle_bins=1 --set training.mask_prefix_share=0.5 \
  --set training.ema_decay=0.999 --set validation.every_epochs=8 \
  "$@"
