# The paper configuration (COFS supplement, "Detailed Architecture and Training Setup")
# for bedroom rooms. Train: cofs train --config configs/bedroom.yaml --data data/bedroom --out runs/bedroom-paper
data:
  dataset: data/bedroom
  train_splits: [train]
  val_splits: [val]
  augment_rotation: any          # uniform 0..360 degrees about +y
network:
  d_model: 256
  value_encoding_dims: 256       # gamma: 128 frequencies x (sin, cos)
  value_encoding_min_freq: 1.5707963267948966  # ATISS: 6.283185307179586 (2 pi), see docs/quality.md
  n_heads: 4
  d_ff: 1024
  n_encoder_layers: 4
  n_decoder_layers: 4
  dropout: 0.1
  norm_first: false
  n_mixtures: 10
  head_hidden: 512
  head_hidden2: 256
  resnet_width: 64               # ResNet-18
  mask_size: 64
training:
  batch_size: 128
  lr: 1.0e-4
  weight_decay: 1.0e-3
  warmup_steps: 2000
  grad_clip: 30
  epochs: 1000
  seed: 1
  mask_min: 0.0                  # masking ratio of C drawn per sequence from U(0, 1)
  mask_max: 1.0
  # Trained from scratch (the paper); the other room types start from this model.
  init_from: ""
validation:
  every_epochs: 5
  batch_size: 128
