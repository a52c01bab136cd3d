#!/usr/bin/env bash
# Session 11: the session-10 wide recipe for one room, from the shipped wide bedroom.pt.
# Usage: scripts/experiments/wide11.sh <room> [--resume]
set -euo pipefail
cd "$(dirname "$0")/../.."
room=$1; shift
exec nice -n 10 "${COFS:-build/cofs}" --threads "${THREADS:-1}" train --config configs/embedded.yaml --data data/$room \
  --out runs/$room-s11-wide --max-steps 3000 --init-from models/bedroom.pt \
  --set network.d_model=192 --set network.value_encoding_dims=192 --set network.d_ff=768 \
  --set network.n_heads=6 --set network.n_encoder_layers=3 --set network.n_decoder_layers=4 \
  --set training.lr_schedule=cosine --set data.dequantize_anneal_start=1200 \
  --set data.dequantize_anneal_steps=1200 --set data.dequantize_angle_bins_final=1 \
  --set training.mask_prefix_share=0.5 --set validation.every_epochs=4 \
  --set training.ema_decay=0.999 "$@"
