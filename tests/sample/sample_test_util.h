// Helpers of the sampler tests: a tiny untrained bedroom model built in memory (for the
// properties that do not depend on the model's quality), a floor plan, the shipped
// trained model's path, and a guard switch's effect on the rules checker's violations.
#pragma once

#include <torch/torch.h>

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "layout/layout.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "sample/sampler.h"
#include "synth/rules.h"

namespace cofs::test {

// Bounds of the tiny model: positions x, z in [-3, 3], y in [0, 3.6]; half sizes
// [0.02, 0.01, 0.01]..[1.5, 1.2, 1.0]; yaw [-pi, pi].
inline AttrBounds tiny_bounds() {
  AttrBounds b;
  b.lo = {-3.0f, 0.0f, -3.0f, 0.02f, 0.01f, 0.01f, static_cast<float>(-M_PI)};
  b.hi = {3.0f, 3.6f, 3.0f, 1.5f, 1.2f, 1.0f, static_cast<float>(M_PI)};
  return b;
}

// An untrained bedroom model (21 classes, up to 13 objects), deterministic weights.
inline LoadedModel tiny_model(int max_objects = 13) {
  ModelConfig c;
  c.n_classes = static_cast<int>(room_type("bedroom").object_types.size());
  c.max_objects = max_objects;
  c.d_model = 32;
  c.value_encoding_dims = 32;
  c.n_heads = 4;
  c.d_ff = 64;
  c.n_encoder_layers = 1;
  c.n_decoder_layers = 1;
  c.head_hidden = 32;
  c.head_hidden2 = 16;
  c.resnet_width = 8;
  c.mask_size = 32;
  c.dropout = 0.0;
  torch::manual_seed(7);
  LoadedModel m;
  m.model = CofsModel(c);
  m.model->eval();
  m.meta.config = c;
  m.meta.room_type = "bedroom";
  m.meta.object_types = room_type("bedroom").object_types;
  m.meta.bounds = tiny_bounds();
  m.meta.room_side = 3.1f;
  m.meta.object_counts.assign(static_cast<size_t>(max_objects) + 1, 0);
  for (int n = 3; n <= max_objects; ++n) m.meta.object_counts[static_cast<size_t>(n)] = 10;
  return m;
}

// Adds by(label) to the class head's bias of each class of m: makes an untrained model draw
// some classes and not others.
template <class By>
void bias_classes(LoadedModel& m, By by) {
  torch::NoGradGuard no_grad;
  auto bias = m.model->class_head->bias;  // (C + 1)
  for (size_t c = 0; c < m.meta.object_types.size(); ++c)
    bias[static_cast<int64_t>(c)] += by(m.meta.object_types[c]);
}

inline FloorPlan test_floor() {
  return FloorPlan::from_points({{-2.5, -2.0}, {2.5, -2.0}, {2.5, 2.0}, {-2.5, 2.0}});
}

// The shipped bedroom model: $COFS_TEST_BEDROOM_MODEL when set (development, e.g. a copy
// of a checkpoint still training), else <source>/models/bedroom.pt.
inline std::filesystem::path shipped_bedroom_model() {
  if (const char* env = std::getenv("COFS_TEST_BEDROOM_MODEL")) return env;
  return std::filesystem::path(COFS_SOURCE_DIR) / "models" / "bedroom.pt";
}

// Another shipped model: <source>/models/<room>.pt.
inline std::filesystem::path shipped_model(const std::string& room) {
  return std::filesystem::path(COFS_SOURCE_DIR) / "models" / (room + ".pt");
}

// The rules checker's violations over the layouts that `counts` accepts (by rule and by
// the layout it is in).
using ViolationFilter = std::function<bool(const Layout&, const RuleViolation&)>;
inline int count_violations(const std::vector<Layout>& layouts, const ViolationFilter& counts) {
  int n = 0;
  for (const Layout& l : layouts) {
    for (const auto& v : check_layout(l).violations) n += counts(l, v) ? 1 : 0;
  }
  return n;
}

// A guard switch (a bool member of SamplingConfig) off and on, the rest of cfg as given:
// the violations counted and the sampler's statistics of each run.
struct GuardSwitch {
  int off = 0, on = 0;
  SampleStats st_off, st_on;
};
inline GuardSwitch guard_switch(Sampler& s, const std::vector<SampleRequest>& reqs,
                                SamplingConfig cfg, bool SamplingConfig::*flag,
                                const ViolationFilter& counts) {
  GuardSwitch g;
  cfg.*flag = false;
  g.off = count_violations(s.sample(reqs, cfg, &g.st_off), counts);
  cfg.*flag = true;
  g.on = count_violations(s.sample(reqs, cfg, &g.st_on), counts);
  return g;
}

}  // namespace cofs::test
