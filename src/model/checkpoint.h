// Self-describing checkpoints: format version, model config, room type, class list,
// attribute bounds, render window and object-count histogram travel with the weights,
// so that a checkpoint alone is enough to sample. Training checkpoints also hold the
// optimizer state and the training position, so `--resume` continues exactly.
//
// File: a torch::serialize archive with "meta" (JSON string), "model/<name>" tensors
// (parameters and buffers; optionally stored as fp16) and "optimizer". Written
// atomically (temp file + rename). Read back only after the zip's CRC-32s check out.
#pragma once

#include <torch/optim/optimizer.h>

#include <filesystem>
#include <string>
#include <vector>

#include "data/dataset_stats.h"
#include "model/cofs_model.h"
#include "model/tokenizer.h"

namespace cofs {

constexpr int kCheckpointFormatVersion = 1;

struct ModelMeta {
  ModelConfig config;
  std::string room_type;
  std::vector<std::string> object_types;  // C names, index = class id
  AttrBounds bounds;                      // normalisation of the 7 continuous attributes
  float room_side = 3.1f;                 // floor-mask window, metres
  std::vector<int> object_counts;         // training histogram, index = number of objects
  std::string train_state;                // JSON: step, epoch, best validation NLL, ...
  std::string train_config;               // JSON of the training config that made it
  std::string command;                    // command line that trained it
  // Commands that rewrote the checkpoint after training, oldest first (`cofs strip`
  // appends its own: re-measured footprints, a scaled fit weight, fp16), so a shipped
  // file records every step that made it, not only its training run. Key "derived_by".
  std::vector<std::string> derived_by;
  // Sampling defaults measured for this model and recorded with it (`cofs strip
  // --guard-chairs on|off`), used where a SamplingConfig leaves them open. Metadata key
  // "sampling_defaults"; a checkpoint without it gets these values.
  // guard_chairs: the guard's chair-at-table test (SamplingConfig::guard_chairs). On 1000
  // test dining rooms it took the shipped dining model's rooms with a dining chair at no
  // table from most to none (KL x1e3 16.4 -> 10.5); the living and bedroom models cannot
  // place their chairs at a table, and with it lost 93% / 68% of them (session 21).
  bool guard_chairs = false;

  // The tokenizer of this model (its classes, bounds, floor window and mask size).
  Tokenizer tokenizer() const {
    return Tokenizer{object_types, bounds, room_side, config.mask_size};
  }

  std::string to_json() const;
  static ModelMeta from_json(const std::string& text, const std::string& where);
};

// `live`: a training run's own weights when `model` holds their moving average (stored as
// "live/<name>"; sampling reads "model/").
void save_checkpoint(const std::filesystem::path& path, CofsModel& model, const ModelMeta& meta,
                     torch::optim::Optimizer* optimizer = nullptr, bool half = false,
                     CofsModel* live = nullptr);

struct LoadedModel {
  ModelMeta meta;
  CofsModel model{nullptr};
};

// Loads onto `device` in eval mode. A missing, corrupt, truncated or incompatible file is
// an InputError naming the path and the problem: the zip CRC-32 of every record is
// verified (LibTorch's reader does not), and every tensor must have the shape the
// model config gives it and (floating) finite values.
LoadedModel load_checkpoint(const std::filesystem::path& path, const torch::Device& device);
ModelMeta read_checkpoint_meta(const std::filesystem::path& path);
// Copies the checkpoint's "live/" weights into `model` (false if it has none; an
// InputError if they do not fit, as load_checkpoint).
bool load_live_weights(const std::filesystem::path& path, CofsModel& model);
// Restores the optimizer state saved with the checkpoint (false if it has none).
bool load_optimizer_state(const std::filesystem::path& path, torch::optim::Optimizer& optimizer);

}  // namespace cofs
