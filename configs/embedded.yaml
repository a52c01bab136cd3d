# The embedded configuration of the shipped models (models/<room>.pt): the paper's
# architecture scaled down to train on a 2-core CPU. Same code as configs/<room>.yaml.
data:
  train_splits: [train]
  val_splits: [val]
  # The paper rotates by any angle (augment_rotation: any, the default). The synthetic
  # rooms are axis-aligned; on a 2-core CPU budget quarter turns learn them faster.
  augment_rotation: quarter
  # Dequantisation noise, U(-1, 1) bins of the mixture on every continuous value (a
  # deviation from the paper, which has none: data.dequantize_bins=0). Without it the
  # synthetic yaws and sizes, which sit on exact values, collapse the yaw head to
  # input-independent spikes (issue 8, docs/quality.md).
  dequantize_bins: 1.0
  # Yaw: U(-8, 8) bins (+-11 degrees); one bin did not stop the collapse (docs/quality.md).
  dequantize_angle_bins: 8.0
network:
  d_model: 128
  value_encoding_dims: 128
  # Lowest frequency of the value encoding gamma: pi / 2 (ATISS: 2 pi, which gives the
  # values x and x + 1, i.e. opposite walls, the same coarse features; docs/quality.md).
  value_encoding_min_freq: 1.5707963267948966
  n_heads: 4
  d_ff: 512
  n_encoder_layers: 2
  n_decoder_layers: 3
  dropout: 0.1
  head_hidden: 256
  head_hidden2: 128
  resnet_width: 16
training:
  batch_size: 32
  lr: 3.0e-4
  weight_decay: 1.0e-3
  warmup_steps: 500
  grad_clip: 30
  epochs: 1000
  seed: 1
  log_every: 25
  checkpoint_every: 100
validation:
  every_epochs: 1
  batch_size: 64
  max_rooms: 256
  # Sample 64 validation rooms every second validation and keep as best.pt the checkpoint
  # whose rooms collide, leave the floor and face the wrong way least.
  sample_rooms: 64
  sample_every: 2
  sample_refresh: once
