// Training configuration: a YAML file with ATISS-like sections (data, network, training,
// validation), overridable per key with `--set section.key=value`. Torch-free.
//
//   data:       dataset, train_splits, val_splits, augment_rotation (any|quarter|none),
//               dequantize_bins, dequantize_angle_bins, dequantize_angle_bins_final,
//               dequantize_anneal_start, dequantize_anneal_steps, max_objects (0 = the room type's
//               limit), size_order_share
//   network:    every ModelConfig field (n_classes / max_objects come from the data)
//   training:   batch_size, lr, weight_decay, warmup_steps, lr_schedule, lr_final_ratio, grad_clip,
//   epochs, max_steps,
//               seed, mask_min, mask_max, mask_prefix_share, workers, ema_decay, log_every,
//               checkpoint_every, init_from
//   validation: every_epochs, every_steps, batch_size, max_rooms, sample_rooms,
//               sample_every, sample_refresh
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "model/model_config.h"

namespace cofs {

struct TrainConfig {
  // data
  std::string dataset;  // folder in ATISS format
  std::vector<std::string> train_splits = {"train"};
  std::vector<std::string> val_splits = {"val"};
  std::string augment_rotation = "any";  // uniform 0..360 degrees (COFS)
  int max_objects = 0;                   // 0 = the room type's max_objects
  // Uniform dequantisation noise on every continuous value, in bins of the 256-bin
  // mixture: U(-d, d) bin widths (2/255 each). A deviation from the paper (0 = the
  // paper): values that sit on exact numbers (quarter-turn yaws, catalogue sizes) let
  // the log-scales reach their floor and the yaw head collapse to input-independent
  // spikes; with the noise the density has a width of about a bin (docs/quality.md).
  double dequantize_bins = 1.0;
  // The same for the yaw, wider: quarter-turn yaws with 1 bin still collapsed (a tiny
  // model copied a yaw shown in C 18% of the time; with 8 bins 92%, docs/quality.md).
  double dequantize_angle_bins = 8.0;
  // Curriculum on the yaw noise: dequantize_angle_bins until step dequantize_anneal_start,
  // then linearly down to dequantize_angle_bins_final over dequantize_anneal_steps steps,
  // then held (anneal_steps 0 = no schedule). The wide noise breaks the collapse early; once the
  // yaw depends on the position, less noise sharpens it (8 bins = +-11 degrees of learned tilt).
  double dequantize_angle_bins_final = 8.0;
  int64_t dequantize_anneal_start = 0;
  int64_t dequantize_anneal_steps = 0;
  // The yaw noise in bins at a training step (counted from this run's step 0).
  double dequantize_angle_bins_at(int64_t step) const;
  // Share of training sequences whose objects come largest floor footprint first (ties in
  // random order) instead of in a random permutation. Beyond the paper (0 = the paper,
  // every order random): the paper notes that a consistent order makes generation easier,
  // and the raw sampler then tends to draw the bed (sofa, table) before the objects that
  // stand beside it. The other sequences keep random orders, so any object can still come
  // first in a condition (draw_object_order in batch.h). Measured in session 11: a bedroom
  // fine-tune with 0.5 learnt the order and collided as often (docs/quality.md).
  double size_order_share = 0.0;
  // network
  ModelConfig network;
  // training (the paper's values)
  int batch_size = 128;
  double lr = 1e-4;
  double weight_decay = 1e-3;
  int warmup_steps = 2000;
  // After the warm-up: "constant" (the paper) or "cosine" down to lr * lr_final_ratio at
  // the last step (max_steps, or epochs * steps per epoch). Positions need precision late
  // in training, which a constant rate does not give (docs/quality.md).
  std::string lr_schedule = "constant";
  double lr_final_ratio = 0.05;
  // The learning rate at a step of a run of total_steps.
  double lr_at(int64_t step, int64_t total_steps) const;
  double grad_clip = 30.0;
  int epochs = 1000;
  int64_t max_steps = 0;  // 0 = epochs * steps per epoch
  uint64_t seed = 1;
  double mask_min = 0.0;  // masking ratio of C drawn per sequence from U(mask_min, mask_max)
  double mask_max = 1.0;
  // Share of sequences whose C is masked as the token sampler sees it (a visible prefix,
  // the rest masked; MaskingOptions::prefix_share). Beyond the paper; 0 = the paper.
  double mask_prefix_share = 0.0;
  // Threads that split each step's rows, each with one intra-op thread (train/parallel_grad.h):
  // 2 on two cores: 1.62x the samples/s of 1 worker with 2 torch threads (README). The dropout
  // masks depend on it, so runs with other counts differ (resume with any). CPU only.
  int workers = 1;
  // Exponential moving average of the weights (beyond the paper; 0 = off, the paper): after
  // each step ema = d ema + (1 - d) w with d = min(ema_decay, (1 + step) / (10 + step)).
  // Validation, best.pt and the weights of last.pt are the average; last.pt keeps the
  // optimizer's own weights beside them ("live/") to resume.
  double ema_decay = 0.0;
  int log_every = 20;          // steps
  int checkpoint_every = 200;  // steps between last.pt writes
  std::string init_from;       // transfer learning from a checkpoint
  // validation
  int val_every_epochs = 5;
  int64_t val_every_steps = 0;  // > 0 overrides val_every_epochs
  int val_batch_size = 128;
  int val_max_rooms = 0;  // 0 = all
  // Plausibility of sampled layouts on the first `sample_rooms` validation floors (their
  // object counts, raw sampler, temperature 1), every `sample_every` validations: rooms
  // with a collision, objects out of the floor, orientation, and on the same floors the
  // collision flagging of eval/behaviour.h (logged; main rank). When on, best.pt is
  // the checkpoint with the lowest implausibility() rather than the lowest NLL.
  int val_sample_rooms = 0;
  int val_sample_every = 1;
  std::string val_sample_refresh = "once";  // token | object | once

  void validate() const;  // throws InputError naming the key
  // "section.key" = value (YAML scalar syntax; lists as [a, b] or a,b).
  void set(const std::string& key, const std::string& value);
  // Applies "section.key=value".
  void apply_override(const std::string& assignment);
  std::string to_json() const;
  std::string to_yaml() const;
  static TrainConfig from_yaml_text(const std::string& text, const std::string& where);
  static TrainConfig from_yaml_file(const std::filesystem::path& path);
};

}  // namespace cofs
