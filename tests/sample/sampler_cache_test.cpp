// The sampler with and without its decoder cache (SamplingConfig::use_cache) on tiny
// random-weight models: for every refresh mode, the same seed gives the same layouts
// (classes exactly, values within 1e-4 — the two paths differ only in float rounding)
// and the same encoder/decoder pass counts, with layouts of different k in one batch,
// objects fixed by a condition (layouts that finish early are dropped from the cache),
// and --max-retries (resampled objects truncate the cache). And a model whose weights are
// exact halves (`cofs strip --half`) samples the same bytes on half and on float panels.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "model/packed_linear.h"
#include "model/tokenizer.h"
#include "sample/sampler.h"
#include "sample_test_util.h"

namespace cofs {
namespace {

// The tiny test model with more decoder layers (the cache keeps layer 0 across memory
// refreshes and recomputes the others, so one layer would not exercise it).
LoadedModel deeper_tiny_model(bool norm_first,
                              const std::string& attribute_order = "translation,size,angle",
                              bool occupancy = false, int grid = 0, bool fit = false,
                              bool class_fit = false, bool angle_fit = false,
                              bool angle_overlap = false, bool angle_walls = false) {
  LoadedModel m = test::tiny_model();
  m.meta.config.n_decoder_layers = 3;
  m.meta.config.n_encoder_layers = 2;
  m.meta.config.norm_first = norm_first;
  m.meta.config.attribute_order = attribute_order;
  m.meta.config.occupancy = occupancy;
  if (occupancy) m.meta.config.occupancy_frame = m.meta.tokenizer().occupancy_frame();
  m.meta.config.translation_grid = grid;
  m.meta.config.translation_fit = fit;
  m.meta.config.angle_fit = angle_fit;
  m.meta.config.angle_fit_overlap = angle_overlap;
  if (angle_walls) {  // the yaw fit's wall part for the even classes only
    m.meta.config.angle_fit_walls = "wall_standing";
    for (int i = 0; i < m.meta.config.n_classes; ++i)
      m.meta.config.angle_fit_wall_classes.push_back(i % 2 == 0);
  }
  if (class_fit) {  // the class's footprint, both quarter turns (any attribute order)
    m.meta.config.translation_fit_footprint = "class";
    m.meta.config.class_overhead.assign(static_cast<size_t>(m.meta.config.n_classes), 0);
    m.meta.config.class_overhead[1] = 1;  // a ceiling class, left out of the occupied floor
    for (int i = 0; i < m.meta.config.n_classes; ++i) {
      m.meta.config.class_footprints.insert(m.meta.config.class_footprints.end(),
                                            {0.3 + 0.05 * i, 0.5 - 0.02 * i});
    }
  }
  torch::manual_seed(17);
  m.model = CofsModel(m.meta.config);
  if (occupancy) {  // it starts at zero: random weights make the test see it
    torch::NoGradGuard no_grad;
    m.model->occupancy->out->weight.normal_(0.0, 0.05);
  }
  m.model->eval();
  return m;
}

void expect_same_layouts(const std::vector<Layout>& a, const std::vector<Layout>& b,
                         const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].objects.size(), b[i].objects.size()) << what << " layout " << i;
    for (size_t j = 0; j < a[i].objects.size(); ++j) {
      const Object& x = a[i].objects[j];
      const Object& y = b[i].objects[j];
      EXPECT_EQ(x.label, y.label) << what << " layout " << i << " object " << j;
      const auto vx = attr_values(x), vy = attr_values(y);
      for (size_t v = 0; v < vx.size(); ++v) {
        EXPECT_NEAR(vx[v], vy[v], 1e-4)
            << what << " layout " << i << " object " << j << " value " << v;
      }
    }
  }
}

// Requests of different k, one with a condition whose last objects are fully given
// (that layout finishes before its last object) and one with scattered fixed tokens.
std::vector<SampleRequest> mixed_requests(const ModelMeta& meta) {
  const FloorPlan floor = test::test_floor();
  std::vector<SampleRequest> reqs;
  for (int k : {2, 6, 4}) {
    SampleRequest r;
    r.floor = floor;
    r.n_objects = k;
    reqs.push_back(r);
  }
  SampleRequest fixed_tail;
  fixed_tail.floor = floor;
  fixed_tail.n_objects = 5;
  for (int j = 0; j < 5; ++j) {
    ObjectCondition oc;
    if (j >= 3) {  // objects 3 and 4 fully given
      oc.label = meta.object_types[static_cast<size_t>(j)];
      oc.values = {0.5f * static_cast<float>(j) - 1.0f, 0.4f, -0.3f, 0.4f, 0.3f, 0.5f, 0.25f};
    } else if (j == 1) {  // a class and a yaw
      oc.label = meta.object_types[2];
      oc.values[6] = -1.0f;
    }
    fixed_tail.condition.objects.push_back(oc);
  }
  reqs.push_back(fixed_tail);
  SampleRequest partial;
  partial.floor = floor;
  partial.n_objects = 3;
  ObjectCondition oc;
  oc.values[0] = 0.7f;  // x only
  oc.values[4] = 0.2f;  // half height only
  partial.condition.objects.push_back(oc);
  reqs.push_back(partial);
  return reqs;
}

void check_cache_on_off(LoadedModel& model, const std::vector<SampleRequest>& reqs, int max_retries,
                        const std::string& what) {
  Sampler sampler(model, torch::kCPU);
  for (Refresh mode : {Refresh::kToken, Refresh::kObject, Refresh::kOnce}) {
    for (uint64_t seed : {1u, 2u}) {
      SamplingConfig cfg;
      cfg.refresh = mode;
      cfg.seed = seed;
      cfg.max_retries = max_retries;
      cfg.temperature = 0.9;
      cfg.use_cache = false;
      SampleStats off_stats, on_stats;
      // Seed 2 of the token sampler: the guard's retries as exact as the first draw.
      cfg.exact_retries = mode == Refresh::kToken && seed == 2;
      const auto off = sampler.sample(reqs, cfg, &off_stats);
      cfg.use_cache = true;
      const auto on = sampler.sample(reqs, cfg, &on_stats);
      const std::string w = what + ", refresh " + refresh_name(mode) + ", seed " +
                            std::to_string(seed) + (cfg.exact_retries ? ", exact retries" : "");
      expect_same_layouts(off, on, w);
      EXPECT_EQ(off_stats.encoder_runs, on_stats.encoder_runs) << w;
      EXPECT_EQ(off_stats.decoder_runs, on_stats.decoder_runs) << w;
      EXPECT_EQ(off_stats.retries, on_stats.retries) << w;
      if (max_retries > 0) {
        EXPECT_GT(on_stats.retries, 0) << w << ": no retry exercised";
      }
    }
  }
}

TEST(SamplerCache, SameLayoutsWithAndWithoutCacheEveryRefreshMode) {
  LoadedModel model = deeper_tiny_model(false);
  check_cache_on_off(model, mixed_requests(model.meta), 0, "post-norm");
}

TEST(SamplerCache, SameLayoutsWithAndWithoutCachePreNormOneLayer) {
  LoadedModel model = deeper_tiny_model(true);
  check_cache_on_off(model, mixed_requests(model.meta), 0, "pre-norm");
  LoadedModel shallow = test::tiny_model();  // one decoder layer: layer 0 is also the last
  check_cache_on_off(shallow, mixed_requests(shallow.meta), 0, "one layer");
}

TEST(SamplerCache, SameLayoutsWithAndWithoutCacheWithRetries) {
  LoadedModel model = deeper_tiny_model(false);
  std::vector<SampleRequest> reqs = mixed_requests(model.meta);
  check_cache_on_off(model, reqs, 3, "max-retries 3");
}

// Another decoder order of the attributes (sizes and yaw before positions), with the
// scattered fixed tokens of mixed_requests and retries; the given values appear exactly.
TEST(SamplerCache, SameLayoutsWithAndWithoutCacheInAnotherAttributeOrder) {
  LoadedModel model = deeper_tiny_model(false, "size,angle,translation");
  const std::vector<SampleRequest> reqs = mixed_requests(model.meta);
  check_cache_on_off(model, reqs, 0, "size,angle,translation");
  check_cache_on_off(model, reqs, 3, "size,angle,translation, max-retries 3");
  Sampler sampler(model, torch::kCPU);
  SamplingConfig cfg;
  cfg.seed = 4;
  const auto out = sampler.sample(reqs, cfg);
  const Layout& partial = out.back();
  ASSERT_EQ(partial.objects.size(), 3u);
  EXPECT_FLOAT_EQ(attr_values(partial.objects[0])[0], 0.7f);
  EXPECT_FLOAT_EQ(attr_values(partial.objects[0])[4], 0.2f);
  const Layout& tail = out[3];
  ASSERT_EQ(tail.objects.size(), 5u);
  EXPECT_EQ(tail.objects[1].label, model.meta.object_types[2]);
  EXPECT_FLOAT_EQ(attr_values(tail.objects[1])[6], -1.0f);
}

// Summed change of the objects' positions along x (axis 0) or z (axis 2), same seed, after
// `change` edits the model's weights (without autograd): whether a part of the network
// reaches the sampler.
template <typename Change>
double position_change(LoadedModel& model, const std::vector<SampleRequest>& reqs, int axis,
                       Change change) {
  SamplingConfig cfg;
  cfg.seed = 4;
  const auto a = Sampler(model, torch::kCPU).sample(reqs, cfg);
  {
    torch::NoGradGuard no_grad;
    change();
  }
  const auto b = Sampler(model, torch::kCPU).sample(reqs, cfg);
  double diff = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    for (size_t j = 0; j < std::min(a[i].objects.size(), b[i].objects.size()); ++j) {
      const Vec3 &p = a[i].objects[j].position, &q = b[i].objects[j].position;
      diff += axis == 0      ? std::abs(p.x - q.x)
              : axis == kYaw ? std::abs(a[i].objects[j].yaw - b[i].objects[j].yaw)
                             : std::abs(p.z - q.z);
    }
  }
  return diff;
}

// The occupancy input: the raster of the objects drawn so far and of the condition's
// fixed footprints, its per-object feature kept in the cache across retries.
TEST(SamplerCache, SameLayoutsWithAndWithoutCacheWithOccupancy) {
  LoadedModel model = deeper_tiny_model(false, "translation,size,angle", true);
  const std::vector<SampleRequest> reqs = mixed_requests(model.meta);
  check_cache_on_off(model, reqs, 0, "occupancy");
  check_cache_on_off(model, reqs, 3, "occupancy, max-retries 3");
  // It reaches the sampler: the same seed gives other layouts with its feature zeroed.
  EXPECT_GT(position_change(model, reqs, 0, [&] { model.model->occupancy->out->weight.zero_(); }),
            1e-3);
}

// The translation grid: tx and tz drawn over the cells of the object's raster, the cells
// kept in the cache with the occupancy feature; and the grid decides where objects go.
TEST(SamplerCache, SameLayoutsWithAndWithoutCacheWithTranslationGrid) {
  LoadedModel model = deeper_tiny_model(false, "translation,size,angle", true, 12);
  const std::vector<SampleRequest> reqs = mixed_requests(model.meta);
  check_cache_on_off(model, reqs, 0, "grid");
  check_cache_on_off(model, reqs, 3, "grid, max-retries 3");
  EXPECT_GT(
      position_change(model, reqs, 2, [&] { model.model->translation_grid->mix->weight.zero_(); }),
      1e-3);  // the cells' learnt features zeroed
  // With the footprint fit: the fit computed when tx is drawn, the same with and without
  // the cache, and its weight moves the objects; the own footprint (sizes and yaw before
  // translation) and the class's (in the paper's order: the class drawn before tx decides).
  for (const bool by_class : {false, true}) {
    LoadedModel fitted =
        deeper_tiny_model(false, by_class ? "translation,size,angle" : "size,angle,translation",
                          true, 12, true, by_class);
    const std::string what = by_class ? "grid with class fit" : "grid with fit";
    const std::vector<SampleRequest> fit_reqs = mixed_requests(fitted.meta);
    check_cache_on_off(fitted, fit_reqs, 0, what);
    check_cache_on_off(fitted, fit_reqs, 3, what + ", max-retries 3");
    EXPECT_GT(position_change(fitted, fit_reqs, 2,
                              [&] { fitted.model->translation_grid->fit_scale.fill_(8.0); }),
              1e-3)
        << what;
  }
}

// The yaw fit (cfg.angle_fit): the penalty read when the yaw is drawn, from the floor and
// the object's drawn position and sizes, the same with and without the cache; its weight
// turns the objects.
TEST(SamplerCache, SameLayoutsWithAndWithoutCacheWithAngleFit) {
  LoadedModel model =
      deeper_tiny_model(false, "translation,size,angle", true, 12, false, false, true);
  const std::vector<SampleRequest> reqs = mixed_requests(model.meta);
  check_cache_on_off(model, reqs, 0, "angle fit");
  check_cache_on_off(model, reqs, 3, "angle fit, max-retries 3");
  {  // narrow yaw components spread over the circle, so the fit has a choice to make
    torch::NoGradGuard no_grad;
    auto& last = *model.model->angle_head[4]->as<torch::nn::Linear>();
    const int64_t k = model.meta.config.n_mixtures;
    last.weight.mul_(0.1);
    last.bias.narrow(0, k, k).copy_(torch::linspace(-0.9, 0.9, k));
    last.bias.narrow(0, 0, k).zero_();
    last.bias.narrow(0, 2 * k, k).fill_(-3.0);  // narrow components
  }
  EXPECT_GT(position_change(model, reqs, kYaw, [&] { model.model->angle_fit->scale.fill_(8.0); }),
            1e-3);
}

// angle_fit_overlap (the area a turned footprint covers of the objects drawn before it): the
// same layouts with and without the cache, and other yaws than the same weights without it.
TEST(SamplerCache, SameLayoutsWithAndWithoutCacheWithAngleFitOverlap) {
  auto make = [](bool overlap, bool walls = false) {
    LoadedModel m = deeper_tiny_model(false, "translation,size,angle", true, 12, false, false, true,
                                      overlap, walls);
    torch::NoGradGuard no_grad;  // narrow yaw components over the circle, a strong weight
    auto& last = *m.model->angle_head[4]->as<torch::nn::Linear>();
    const int64_t k = m.meta.config.n_mixtures;
    last.weight.mul_(0.1);
    last.bias.narrow(0, k, k).copy_(torch::linspace(-0.9, 0.9, k));
    last.bias.narrow(0, 0, k).zero_();
    last.bias.narrow(0, 2 * k, k).fill_(-3.0);
    m.model->angle_fit->scale.fill_(8.0);
    return m;
  };
  LoadedModel with = make(true), without = make(false);
  const std::vector<SampleRequest> reqs = mixed_requests(with.meta);
  check_cache_on_off(with, reqs, 0, "angle fit overlap");
  check_cache_on_off(with, reqs, 3, "angle fit overlap, max-retries 3");
  SamplingConfig cfg;
  cfg.seed = 5;
  cfg.max_retries = 0;
  const auto a = Sampler(with, torch::kCPU).sample(reqs, cfg);
  const auto b = Sampler(without, torch::kCPU).sample(reqs, cfg);
  double change = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    for (size_t j = 0; j < std::min(a[i].objects.size(), b[i].objects.size()); ++j)
      change = std::max(change, std::abs(double(a[i].objects[j].yaw - b[i].objects[j].yaw)));
  }
  EXPECT_GT(change, 1e-3) << "the overlap changed no yaw";
  // angle_fit_walls "wall_standing" (session 36): the classes reach the fit on both paths, and
  // the odd classes lose their wall penalty.
  LoadedModel walls = make(true, true);
  check_cache_on_off(walls, reqs, 0, "angle fit overlap, wall classes");
  check_cache_on_off(walls, reqs, 3, "angle fit overlap, wall classes, max-retries 3");
  const auto c = Sampler(walls, torch::kCPU).sample(reqs, cfg);
  change = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    for (size_t j = 0; j < std::min(a[i].objects.size(), c[i].objects.size()); ++j)
      change = std::max(change, std::abs(double(a[i].objects[j].yaw - c[i].objects[j].yaw)));
  }
  EXPECT_GT(change, 1e-3) << "the wall classes changed no yaw";
}

// layout_nll is the refresh-token sampler's NLL with k given: decoder position t's token
// given C with every token before t in the decoder's order, summed (classes over the C
// classes, no end token). Computed here from forward() and token_nll() with those masks,
// in the paper's order and in another one.
TEST(SamplerCache, LayoutNllConditionsOnTheTokensBeforeEachInTheDecodersOrder) {
  torch::NoGradGuard no_grad;
  for (const std::string order : {"translation,size,angle", "angle,size,translation"}) {
    LoadedModel model = deeper_tiny_model(false, order);
    Sampler sampler(model, torch::kCPU);
    SamplingConfig cfg;
    cfg.seed = 9;
    SampleRequest r;
    r.floor = test::test_floor();
    r.n_objects = 3;
    const Layout l = sampler.sample({r}, cfg).at(0);
    const ModelConfig& mc = model.meta.config;
    const RoomTokens rt = model.meta.tokenizer().encode(l, 0.0, {});
    const int64_t k = rt.n_objects();
    const auto slots = mc.decoder_slots();
    const auto tokens = mc.decoder_tokens();
    double want = 0;
    for (int64_t t = 0; t < k * kTokensPerObject; ++t) {
      auto masked = torch::zeros({1, k, kTokensPerObject}, torch::kBool);  // token order
      for (int64_t j = 0; j < k; ++j) {
        for (int c = 0; c < kTokensPerObject; ++c) {
          masked[0][j][c] = j * kTokensPerObject + slots[static_cast<size_t>(c)] >= t;
        }
      }
      ModelInput in;
      in.floor = torch::tensor(rt.floor).view({1, 1, mc.mask_size, mc.mask_size});
      in.seq_cls = torch::tensor(rt.cls, torch::kLong).view({1, k});
      in.seq_val = torch::tensor(rt.val).view({1, k, 7});
      in.cond_cls = torch::where(masked.select(2, 0), torch::full_like(in.seq_cls, mc.mask_token()),
                                 in.seq_cls);
      in.cond_val = in.seq_val;
      in.cond_masked = masked.narrow(2, 1, 7);
      in.n_objects = torch::full({1}, k, torch::kLong);
      const ModelOutput out = model.model->forward(in);
      const TokenNll nll = model.model->token_nll(out, in);
      const int64_t j = t / kTokensPerObject, c = tokens[static_cast<size_t>(t % kTokensPerObject)];
      // k is given: the class over the C classes only, without the end token.
      want += c == 0 ? -torch::log_softmax(out.cls_logits[0][j].narrow(0, 0, mc.n_classes),
                                           0)[in.seq_cls[0][j].item<int64_t>()]
                            .item<double>()
                     : nll.cont[0][j][c - 1].item<double>();
    }
    const auto [got, n] = sampler.layout_nll(l);
    EXPECT_EQ(n, k * kTokensPerObject) << order;
    EXPECT_NEAR(got, want, 1e-4) << order;
  }
}

TEST(SamplerCache, SingleLayoutAndSameSeedRepeats) {
  LoadedModel model = deeper_tiny_model(false);
  Sampler sampler(model, torch::kCPU);
  SampleRequest r;
  r.floor = test::test_floor();
  r.n_objects = 8;
  SamplingConfig cfg;
  for (Refresh mode : {Refresh::kToken, Refresh::kObject, Refresh::kOnce}) {
    cfg.refresh = mode;
    cfg.use_cache = true;
    const auto a = sampler.sample({r}, cfg);
    const auto b = sampler.sample({r}, cfg);
    expect_same_layouts(a, b, std::string("repeat, refresh ") + refresh_name(mode));
    cfg.use_cache = false;
    expect_same_layouts(a, sampler.sample({r}, cfg),
                        std::string("batch 1, refresh ") + refresh_name(mode));
  }
}

// 8-bit rows (cofs --int8): the layers get 8-bit rows, the same seed gives the same
// layouts, and near-greedy layouts (temperature 0.05, one layout at a time: one-row steps,
// the 8-bit path) keep the float network's classes with values close to its, though not
// all equal to them (it does quantise).
TEST(SamplerCache, Int8RowsAreDeterministicAndCloseToTheFloatNetwork) {
  if (!packed_linear_uses_avx2()) GTEST_SKIP() << "8-bit rows need the AVX2 kernel";
  struct Restore {
    ~Restore() { set_packed_int8(false); }
  } restore;
  LoadedModel model = deeper_tiny_model(false);
  Sampler sampler(model, torch::kCPU);
  const auto reqs = mixed_requests(model.meta);
  SamplingConfig cfg;
  cfg.refresh = Refresh::kOnce;
  cfg.seed = 3;
  cfg.temperature = 0.05;
  std::vector<Layout> exact;
  for (const auto& r : reqs) exact.push_back(sampler.sample({r}, cfg)[0]);
  set_packed_int8(true);
  const PackCounts c0 = packed_weight_counts();
  std::vector<Layout> quantised;
  for (const auto& r : reqs) quantised.push_back(sampler.sample({r}, cfg)[0]);
  EXPECT_GT(packed_weight_counts().int8, c0.int8) << "no layer was packed in 8 bits";
  const auto batch = sampler.sample(reqs, cfg);
  expect_same_layouts(batch, sampler.sample(reqs, cfg), "int8, the same seed twice");
  std::vector<double> diffs;
  ASSERT_EQ(exact.size(), quantised.size());
  for (size_t i = 0; i < exact.size(); ++i) {
    ASSERT_EQ(exact[i].objects.size(), quantised[i].objects.size()) << "layout " << i;
    for (size_t j = 0; j < exact[i].objects.size(); ++j) {
      EXPECT_EQ(exact[i].objects[j].label, quantised[i].objects[j].label)
          << "layout " << i << " object " << j;
      const auto a = attr_values(exact[i].objects[j]), b = attr_values(quantised[i].objects[j]);
      for (size_t v = 0; v < a.size(); ++v) diffs.push_back(std::abs(double(a[v]) - b[v]));
    }
  }
  // A component choice can flip (a yaw lands on its neighbouring spike), the rest moves by
  // the quantisation error: nine in ten values within 2 cm (or 0.02 rad).
  std::sort(diffs.begin(), diffs.end());
  ASSERT_FALSE(diffs.empty());
  EXPECT_LT(diffs[diffs.size() * 9 / 10], 0.02);
  EXPECT_GT(diffs.back(), 0.0) << "the 8-bit network sampled the float network's values exactly";
}

TEST(SamplerCache, HalfWeightsSampleTheSameBytesOnHalfAndFloatPanels) {
  struct Restore {
    ~Restore() { set_packed_half(true); }
  } restore;
  LoadedModel model = deeper_tiny_model(false);
  {
    torch::NoGradGuard no_grad;  // the weights a checkpoint from `cofs strip --half` holds
    for (auto& p : model.model->parameters()) p.copy_(p.to(torch::kHalf).to(torch::kFloat));
    for (auto& b : model.model->buffers()) {
      if (b.is_floating_point()) b.copy_(b.to(torch::kHalf).to(torch::kFloat));
    }
  }
  Sampler sampler(model, torch::kCPU);
  const auto reqs = mixed_requests(model.meta);
  for (Refresh mode : {Refresh::kToken, Refresh::kObject, Refresh::kOnce}) {
    SamplingConfig cfg;
    cfg.refresh = mode;
    cfg.seed = 3;
    cfg.temperature = 0.9;
    set_packed_half(false);
    const PackCounts c0 = packed_weight_counts();
    const auto full = sampler.sample(reqs, cfg);
    set_packed_half(true);
    const PackCounts c1 = packed_weight_counts();
    const auto half = sampler.sample(reqs, cfg);
    const PackCounts c2 = packed_weight_counts();
    const std::string what = std::string("refresh ") + refresh_name(mode);
    if (mode == Refresh::kToken) {  // the first runs pack every layer, in each form
      EXPECT_GT(c1.full, c0.full) << what;
      if (packed_linear_uses_avx2()) {
        EXPECT_GT(c2.half, c1.half) << what << ": no layer got half panels";
        EXPECT_EQ(c2.full, c1.full) << what << ": a layer kept float panels";
      }
    }
    ASSERT_EQ(full.size(), half.size());
    for (size_t i = 0; i < full.size(); ++i) {
      ASSERT_EQ(full[i].objects.size(), half[i].objects.size()) << what << " layout " << i;
      for (size_t j = 0; j < full[i].objects.size(); ++j) {
        EXPECT_EQ(full[i].objects[j].label, half[i].objects[j].label) << what;
        EXPECT_EQ(attr_values(full[i].objects[j]), attr_values(half[i].objects[j]))
            << what << " layout " << i << " object " << j;
      }
    }
  }
}

}  // namespace
}  // namespace cofs
