// Shared by the model and training tests: a tiny network configuration and a random
// teacher-forcing batch for it.
#pragma once

#include <torch/torch.h>

#include "model/cofs_model.h"

namespace cofs {
namespace test {

// 1 encoder + 2 decoder layers of width 32, 4 heads, ResNet width 8, no dropout.
inline ModelConfig tiny_model_config() {
  ModelConfig c;
  c.n_classes = 5;
  c.max_objects = 4;
  c.d_model = 32;
  c.value_encoding_dims = 32;
  c.n_heads = 4;
  c.d_ff = 64;
  c.n_encoder_layers = 1;
  c.n_decoder_layers = 2;
  c.head_hidden = 32;
  c.head_hidden2 = 16;
  c.resnet_width = 8;
  c.dropout = 0.0;
  return c;
}

// b rows of up to k objects (1..k each), half of C's values masked; from torch's generator.
inline ModelInput random_model_input(const ModelConfig& c, int64_t b, int64_t k) {
  ModelInput in;
  in.floor = torch::rand({b, 1, c.mask_size, c.mask_size});
  in.seq_cls = torch::randint(0, c.n_classes, {b, k}, torch::kLong);
  in.seq_val = torch::rand({b, k, 7}) * 2 - 1;
  in.cond_cls = in.seq_cls.clone();
  in.cond_val = in.seq_val.clone();
  in.cond_masked = torch::rand({b, k, 7}) < 0.5;
  in.n_objects = torch::randint(1, k + 1, {b}, torch::kLong);
  return in;
}

}  // namespace test
}  // namespace cofs
