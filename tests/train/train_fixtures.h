// Shared by the training tests: a small synthetic dataset on disk and a tiny config.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>

#include "data/dataset.h"
#include "layout/room_type.h"
#include "synth/synth.h"
#include "train/train_config.h"

namespace cofs {
namespace test {

namespace fs = std::filesystem;

inline fs::path temp_dir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("cofs_train_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

// A small synthetic dataset; all rooms in train and val so that validation
// measures how well the rooms were memorised.
inline fs::path make_dataset(const std::string& name, size_t n_rooms,
                             const std::string& room = "bedroom") {
  const fs::path dir = temp_dir(name) / "data";
  const auto rooms = synth_rooms(room_type(room), 7, n_rooms);
  write_dataset(dir, rooms, room, SplitFractions{1.0, 0.0}, 1, true);
  return dir;
}

inline TrainConfig tiny_config(const fs::path& data) {
  TrainConfig c;
  c.dataset = data.string();
  c.val_splits = {"train"};
  c.augment_rotation = "none";
  c.network.d_model = 64;
  c.network.value_encoding_dims = 64;
  c.network.n_heads = 4;
  c.network.d_ff = 128;
  c.network.n_encoder_layers = 1;
  c.network.n_decoder_layers = 2;
  c.network.head_hidden = 64;
  c.network.head_hidden2 = 64;
  c.network.resnet_width = 8;
  c.network.dropout = 0.0;
  c.batch_size = 8;
  c.lr = 2e-3;
  c.warmup_steps = 10;
  c.log_every = 10;
  c.checkpoint_every = 50;
  c.val_every_steps = 50;
  return c;
}

}  // namespace test
}  // namespace cofs
