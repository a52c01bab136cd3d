# The embedded configuration of the shipped models (models/<room>.pt): the paper's
# architecture scaled down to train on a 2-core CPU. Same code as configs/<room>.yaml.
data:
  train_splits: [train]
  val_splits: [val]
  # The paper rotates by any angle (augment_rotation: any, the default). The synthetic
  # rooms are axis-aligned; on a 2-core CPU budget quarter turns learn them faster.
  augment_rotation: quarter
network:
  d_model: 128
  value_encoding_dims: 128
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
