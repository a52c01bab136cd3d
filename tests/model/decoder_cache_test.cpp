// Incremental decoding (DecoderCache, CofsModelImpl::decode_step) against the uncached
// decoder on tiny random-weight models: decoder states, class logits and mixture
// parameters agree within 1e-5 at every position, whether positions are fed one at a
// time or several at once, when the memory changes between steps (the refresh modes),
// after rows are dropped and after a truncation with changed tokens; post- and pre-norm;
// batch 1 (matrix-vector products) and 3; with the object summary, another attribute
// order, and the occupancy input (its per-object feature kept in the cache), the translation
// grid and its fit, and the yaw fit.
// Also: the split encoder (boundary feature passed in) is bit-identical to encode().
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "layout/layout.h"
#include "model/cofs_model.h"

namespace cofs {
namespace {

ModelConfig cache_config(bool norm_first, int decoder_layers, bool summary = false,
                         const std::string& order = "translation,size,angle",
                         bool occupancy = false, int grid = 0, bool fit = false,
                         bool class_fit = false, bool angle_fit = false) {
  ModelConfig c;
  c.n_classes = 6;
  c.max_objects = 5;
  c.d_model = 32;
  c.value_encoding_dims = 32;
  c.n_heads = 4;
  c.d_ff = 64;
  c.n_encoder_layers = 2;
  c.n_decoder_layers = decoder_layers;
  c.head_hidden = 32;
  c.head_hidden2 = 16;
  c.resnet_width = 8;
  c.mask_size = 32;
  c.dropout = 0.1;  // eval mode: off
  c.norm_first = norm_first;
  c.object_summary = summary;
  c.attribute_order = order;
  c.occupancy = occupancy;
  if (occupancy) c.occupancy_frame = {-3, 3, -3, 3, 0.1, 1.5, 0.1, 1.5, -M_PI, M_PI, 3.1};
  c.translation_grid = grid;
  c.translation_fit = fit;
  c.angle_fit = angle_fit;
  if (class_fit) {  // the class's footprint, both quarter turns (any attribute order)
    c.translation_fit_footprint = "class";
    c.class_overhead.assign(static_cast<size_t>(c.n_classes), 0);
    c.class_overhead[1] = 1;  // a ceiling class, left out of the occupied floor
    for (int i = 0; i < c.n_classes; ++i) {
      c.class_footprints.insert(c.class_footprints.end(), {0.3 + 0.1 * i, 0.6 - 0.05 * i});
    }
  }
  return c;
}

// The object summary and the occupancy feature start at zero (a no-op): random weights
// make the tests see them.
void randomise_summary(CofsModel& m) {
  torch::NoGradGuard no_grad;
  if (m->object_summary) {
    m->object_summary->weight.normal_(0.0, 0.05);
    m->object_summary->bias.normal_(0.0, 0.05);
  }
  if (m->occupancy) {
    m->occupancy->out->weight.normal_(0.0, 0.05);
    m->occupancy->out->bias.normal_(0.0, 0.05);
  }
}

ModelInput random_input(const ModelConfig& c, int64_t b, int64_t k, uint64_t seed) {
  torch::manual_seed(seed);
  ModelInput in;
  in.floor =
      (torch::rand({b, 1, c.mask_size, c.mask_size}) > 0.3).to(torch::kFloat);  // (B, 1, m, m)
  in.seq_cls = torch::randint(0, c.n_classes, {b, k}, torch::kLong);            // (B, K)
  in.seq_val = torch::rand({b, k, 7}) * 2 - 1;                                  // (B, K, 7)
  in.cond_cls = torch::where(torch::rand({b, k}) < 0.5, in.seq_cls,
                             torch::full_like(in.seq_cls, c.mask_token()));
  in.cond_val = in.seq_val.clone();
  in.cond_masked = torch::rand({b, k, 7}) < 0.5;  // (B, K, 7)
  in.n_objects = torch::full({b}, k, torch::kLong);
  return in;
}

double max_diff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

// Decoder state, class logits and the mixture heads at position t: cached (with the
// sampler's step heads; the translation grid's cells from the cache) vs decode() (with the
// teacher-forcing heads, the cells from occupancy_pass).
void expect_same_at(CofsModel& m, const torch::Tensor& cached_h, const torch::Tensor& memory,
                    const torch::Tensor& memory_mask, const ModelInput& in, int64_t t,
                    const std::string& what, const torch::Tensor& scene, DecoderCache& cache) {
  auto ref =
      m->decode(memory, memory_mask, in.seq_cls, in.seq_val, t + 1, scene).select(1, t);  // (B, D)
  EXPECT_LT(max_diff(cached_h, ref), 1e-5) << what << " position " << t;
  EXPECT_LT(max_diff(m->class_logits_step(cached_h), m->class_logits(ref)), 1e-5)
      << what << " logits at " << t;
  const int64_t j = t / kTokensPerObject;
  const bool grid = m->translation_grid && j < in.seq_val.size(1);
  torch::Tensor cells, cached_cells, tx;
  if (grid) {
    cells = m->occupancy_pass(in.seq_val, scene, j, j, true, in.seq_cls)
                .cells.select(1, 0);  // (B, C_L, G, G)
    cached_cells = m->grid_cells_step(cache, in.seq_val, j, in.seq_cls);
    EXPECT_LT(max_diff(cached_cells, cells), 1e-5) << what << " cells at " << t;
    tx = in.seq_val.select(1, j).select(1, kTx);
  }
  for (int attr : {0, 2, 3, 6}) {
    if ((attr == 0 || attr == 2) && m->translation_grid && !grid) continue;
    torch::Tensor floor, val;  // the yaw fit reads the floor and the object's values
    if (attr == kYaw && m->angle_fit) {
      if (j >= in.seq_val.size(1)) continue;
      floor = scene.narrow(1, 0, 1);
      val = in.seq_val.select(1, j);
    }
    // The yaw fit's penalty (up to kAngleFitMax) reads the means: rounding shows a little more.
    EXPECT_LT(max_diff(m->mixture_params_step(cached_h, attr, cached_cells, tx, floor, val),
                       m->mixture_params(ref, attr, cells, tx, floor, val)),
              floor.defined() ? 1e-4 : 1e-5)
        << what << " mixture " << attr << " at " << t;
  }
}

// b = 1 exercises the matrix-vector path (one row per step), b = 3 the GEMM path.
void run_all_modes(bool norm_first, int layers, int64_t b, bool summary = false,
                   const std::string& order = "translation,size,angle", bool occupancy = false,
                   int grid = 0, bool fit = false, bool class_fit = false, bool angle_fit = false) {
  torch::NoGradGuard no_grad;
  const ModelConfig c =
      cache_config(norm_first, layers, summary, order, occupancy, grid, fit, class_fit, angle_fit);
  torch::manual_seed(3);
  CofsModel m(c);
  randomise_summary(m);
  m->eval();
  const int64_t k = 4, s = k * kTokensPerObject + 1;
  const std::string what = std::string(norm_first ? "pre-norm" : "post-norm") + ", " +
                           std::to_string(layers) + " layers, batch " + std::to_string(b) +
                           (summary ? ", object summary" : "") + (occupancy ? ", occupancy" : "") +
                           (grid > 0 ? ", grid " + std::to_string(grid) : "") +
                           (fit ? (class_fit ? ", class fit" : ", fit") : "") +
                           (angle_fit ? ", angle fit" : "") + ", " + order;
  const ModelInput in = random_input(c, b, k, 11);
  auto [memory, memory_mask] = m->encode(in);
  const torch::Tensor scene = m->occupancy_scene(in);  // (B, 2, m, m) or undefined

  // One memory for the whole sequence (refresh once), one position per step.
  {
    DecoderCache cache;
    cache.scene = scene;
    m->set_memory(cache, memory, memory_mask);
    for (int64_t t = 0; t < s; ++t) {
      expect_same_at(m, m->decode_step(cache, in.seq_cls, in.seq_val, t), memory, memory_mask, in,
                     t, what + ", once", scene, cache);
    }
  }
  // Positions skipped (fed several at once), as when tokens are fixed.
  {
    DecoderCache cache;
    cache.scene = scene;
    m->set_memory(cache, memory, memory_mask);
    for (int64_t t : {2, 3, 9, 10, 11, 20, 32}) {
      expect_same_at(m, m->decode_step(cache, in.seq_cls, in.seq_val, t), memory, memory_mask, in,
                     t, what + ", jumps", scene, cache);
    }
  }
  // Back into the previous object (its last token in the decoder's order redrawn after
  // the next object began): what depends on it, the next object's occupancy included, is
  // recomputed.
  {
    DecoderCache cache;
    cache.scene = scene;
    m->set_memory(cache, memory, memory_mask);
    ModelInput x = in;
    x.seq_val = in.seq_val.clone();
    for (int64_t t = 0; t < 20; ++t) m->decode_step(cache, x.seq_cls, x.seq_val, t);
    const int last = c.decoder_tokens()[kTokensPerObject - 1] - 1;  // attribute at slot 7
    x.seq_val.select(1, 1).select(1, last).mul_(-0.5);              // token 15, read at position 16
    for (int64_t t = 16; t < s; ++t) {
      expect_same_at(m, m->decode_step(cache, x.seq_cls, x.seq_val, t), memory, memory_mask, x, t,
                     what + ", back into the previous object", scene, cache);
    }
  }
  // A new memory at every step (refresh token) or at every object start (refresh object).
  for (int every : {1, kTokensPerObject}) {
    DecoderCache cache;
    cache.scene = scene;
    torch::Tensor mem, mask;
    for (int64_t t = 0; t < s; ++t) {
      if (t % every == 0) {
        ModelInput changed = in;
        changed.cond_masked = in.cond_masked.clone();
        changed.cond_masked.view({-1}).narrow(0, 0, std::min<int64_t>(t, b * k * 7)).fill_(false);
        std::tie(mem, mask) = m->encode(changed);
        m->set_memory(cache, mem, mask);
      }
      expect_same_at(m, m->decode_step(cache, in.seq_cls, in.seq_val, t), mem, mask, in, t,
                     what + (every == 1 ? ", new memory per token" : ", new memory per object"),
                     scene, cache);
    }
  }
  // Rows dropped half-way, then a truncation after the tokens of object 2 change (a retry).
  if (b == 3) {
    DecoderCache cache;
    cache.scene = scene;
    m->set_memory(cache, memory, memory_mask);
    for (int64_t t = 0; t < 12; ++t) m->decode_step(cache, in.seq_cls, in.seq_val, t);
    auto rows = torch::tensor(std::vector<int64_t>{0, 2}, torch::kLong);
    cache.keep_rows(rows);
    ModelInput sub = in;
    sub.seq_cls = in.seq_cls.index_select(0, rows).clone();
    sub.seq_val = in.seq_val.index_select(0, rows).clone();
    auto sub_mem = memory.index_select(0, rows), sub_mask = memory_mask.index_select(0, rows);
    auto sub_scene = scene.defined() ? scene.index_select(0, rows) : scene;
    for (int64_t t = 12; t < 22; ++t) {
      expect_same_at(m, m->decode_step(cache, sub.seq_cls, sub.seq_val, t), sub_mem, sub_mask, sub,
                     t, what + ", rows dropped", sub_scene, cache);
    }
    sub.seq_cls.select(1, 2).fill_(1);
    sub.seq_val.select(1, 2).mul_(-0.5);
    cache.truncate(2 * kTokensPerObject + 1);
    for (int64_t t = 2 * kTokensPerObject + 1; t < s; ++t) {
      expect_same_at(m, m->decode_step(cache, sub.seq_cls, sub.seq_val, t), sub_mem, sub_mask, sub,
                     t, what + ", truncated", sub_scene, cache);
    }
  }
}

TEST(DecoderCache, MatchesUncachedDecoderPostNorm) {
  for (int64_t b : {3, 1}) {
    run_all_modes(false, 3, b);
    run_all_modes(false, 1, b);
  }
}

TEST(DecoderCache, MatchesUncachedDecoderPreNorm) {
  for (int64_t b : {3, 1}) {
    run_all_modes(true, 3, b);
    run_all_modes(true, 1, b);
  }
}

TEST(DecoderCache, MatchesUncachedDecoderWithObjectSummary) {
  for (int64_t b : {3, 1}) run_all_modes(false, 2, b, true);
}

TEST(DecoderCache, MatchesUncachedDecoderInAnotherAttributeOrder) {
  for (int64_t b : {3, 1}) {
    run_all_modes(false, 2, b, false, "size,angle,translation");
    run_all_modes(true, 2, b, true, "angle,translation,size");
  }
}

TEST(DecoderCache, MatchesUncachedDecoderWithOccupancy) {
  for (int64_t b : {3, 1}) {
    run_all_modes(false, 2, b, false, "translation,size,angle", true);
    run_all_modes(true, 1, b, true, "size,angle,translation", true);
  }
}

// The translation grid: tx and tz read the object's cell features, which the cache keeps
// with the occupancy feature (and recomputes after a retry reaches back into an object).
TEST(DecoderCache, MatchesUncachedDecoderWithTranslationGrid) {
  for (int64_t b : {3, 1}) {
    run_all_modes(false, 2, b, false, "translation,size,angle", true, 8);
    run_all_modes(true, 1, b, false, "size,angle,translation", true, 12);
    // The footprint fit reads the object's own sizes and yaw: the cached sampler computes
    // it when tx is drawn, not with the cells at the object's first position.
    run_all_modes(false, 2, b, false, "size,angle,translation", true, 8, true);
    // The class footprint reads the object's class, drawn at its first position: in the
    // paper's order, computed when tx is drawn too.
    run_all_modes(false, 2, b, false, "translation,size,angle", true, 8, true, true);
    // The yaw fit reads the floor and the object's drawn position and sizes.
    run_all_modes(false, 2, b, false, "translation,size,angle", true, 8, true, true, true);
  }
}

// The decoder follows attribute_order and stays causal in it: with sizes first, an
// object's translation mixtures read its sizes, and its size mixtures do not read its
// translation; in the paper's order the other way round. The outputs stay in the fixed
// order (mix_params[..., a] is attribute a's).
TEST(DecoderCache, AttributeOrderDecidesWhatEachTokenReads) {
  torch::NoGradGuard no_grad;
  for (const std::string order : {"translation,size,angle", "size,angle,translation"}) {
    const ModelConfig c = cache_config(false, 2, false, order);
    torch::manual_seed(5);
    CofsModel m(c);
    m->eval();
    const ModelInput in = random_input(c, 2, 3, 21);
    const ModelOutput base = m->forward(in);
    auto changed = [&](int attr) {  // object 1's attribute `attr` moved
      ModelInput x = in;
      x.seq_val = in.seq_val.clone();
      x.seq_val.select(1, 1).select(1, attr).mul_(-0.7).add_(0.1);
      return m->forward(x).mix_params.select(1, 1);  // (B, 7, 3M)
    };
    auto moved = [&](const torch::Tensor& mix, int attr) {
      return max_diff(mix.select(1, attr), base.mix_params.select(1, 1).select(1, attr)) > 1e-6;
    };
    const bool sizes_first = order[0] == 's';
    const torch::Tensor after_sx = changed(kSx), after_tx = changed(kTx);
    EXPECT_EQ(moved(after_sx, kTz), sizes_first) << order << ": tz reads sx";
    EXPECT_EQ(moved(after_tx, kSz), !sizes_first) << order << ": sz reads tx";
    EXPECT_EQ(moved(after_tx, kYaw), !sizes_first) << order << ": yaw reads tx";
    EXPECT_TRUE(moved(after_sx, kSy)) << order << ": sy reads sx";
    EXPECT_FALSE(moved(after_sx, kSx)) << order << ": a token never reads itself";
  }
}

TEST(DecoderCache, SplitEncoderIsBitIdentical) {
  torch::NoGradGuard no_grad;
  const ModelConfig c = cache_config(false, 2);
  torch::manual_seed(5);
  CofsModel m(c);
  m->eval();
  const ModelInput in = random_input(c, 4, 3, 2);
  auto [mem_a, mask_a] = m->encode(in);
  auto [mem_b, mask_b] = m->encode(in, m->boundary_feature(in.floor));
  EXPECT_TRUE(torch::equal(mem_a, mem_b));
  EXPECT_TRUE(torch::equal(mask_a, mask_b));
}

TEST(DecoderCache, DecoderInputsMatchDecode) {
  torch::NoGradGuard no_grad;
  const ModelConfig c = cache_config(false, 1);
  torch::manual_seed(6);
  CofsModel m(c);
  m->eval();
  const ModelInput in = random_input(c, 2, 3, 4);
  const int64_t s = 3 * kTokensPerObject + 1, d = c.d_model;
  auto tok = m->embed_tokens(in.seq_cls, in.seq_val, torch::Tensor())
                 .reshape({2, 3 * kTokensPerObject, d});
  auto sos = m->class_embedding->weight[c.sos_token()].view({1, 1, d}).expand({2, 1, d});
  auto all = torch::cat({sos, tok.narrow(1, 0, s - 1)}, 1) +
             m->position_embedding->weight.narrow(0, 0, s).unsqueeze(0);
  for (auto [a, e] : {std::pair<int64_t, int64_t>{0, 1}, {0, s}, {5, 17}, {16, s}}) {
    EXPECT_TRUE(
        torch::equal(m->decoder_inputs(in.seq_cls, in.seq_val, a, e), all.narrow(1, a, e - a)))
        << "positions [" << a << ", " << e << ")";
  }
  // One position a > 0 (a decoding step) is built on raw floats: every class and value
  // slot, equal up to the rounding of sin and cos.
  for (int64_t a = 1; a < s; ++a) {
    EXPECT_LT(max_diff(m->decoder_inputs(in.seq_cls, in.seq_val, a, a + 1), all.narrow(1, a, 1)),
              1e-5)
        << "position " << a;
  }
}

}  // namespace
}  // namespace cofs

namespace cofs {
namespace {

// Copies into `dst` every parameter `src` has (all but the object summary).
void copy_shared_parameters(CofsModel& dst, CofsModel& src) {
  auto from = src->named_parameters();
  for (auto& p : dst->named_parameters()) {
    if (const auto* t = from.find(p.key())) p.value().copy_(*t);
  }
}

// Any range of positions equals the same rows of the whole sequence's inputs, and the
// summary lands exactly at positions 8, 16, ...: the inputs minus the summary-free model's
// (same weights otherwise) are zero elsewhere and object_summary(object j) at 8 (j + 1).
TEST(DecoderCache, ObjectSummaryLandsAfterEachObjectAndAnyRangeAgrees) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(6);
  CofsModel plain(cache_config(false, 1));
  CofsModel m(cache_config(false, 1, true));
  copy_shared_parameters(m, plain);
  randomise_summary(m);
  m->eval();
  plain->eval();
  const ModelInput in = random_input(m->config(), 2, 3, 4);
  const int64_t s = 3 * kTokensPerObject + 1, d = m->config().d_model;
  auto all = m->decoder_inputs(in.seq_cls, in.seq_val, 0, s);  // (2, S, D)
  auto diff = all - plain->decoder_inputs(in.seq_cls, in.seq_val, 0, s);
  auto emb = m->embed_tokens(in.seq_cls, in.seq_val, torch::Tensor());  // (2, 3, 8, D)
  for (int64_t p = 0; p < s; ++p) {
    if (p >= kTokensPerObject && p % kTokensPerObject == 0) {
      const int64_t j = p / kTokensPerObject - 1;
      auto want = m->object_summary(emb.select(1, j).reshape({2, kTokensPerObject * d}));
      EXPECT_LT(max_diff(diff.select(1, p), want), 1e-5) << "position " << p;
    } else {
      EXPECT_EQ(diff.select(1, p).abs().max().item<double>(), 0.0) << "position " << p;
    }
  }
  for (auto [a, e] : {std::pair<int64_t, int64_t>{0, 1},
                      {0, 9},
                      {8, 9},
                      {9, 10},
                      {7, 17},
                      {16, 17},
                      {17, s},
                      {1, s}}) {
    EXPECT_LT(max_diff(m->decoder_inputs(in.seq_cls, in.seq_val, a, e), all.narrow(1, a, e - a)),
              1e-5)
        << "positions [" << a << ", " << e << ")";
  }
}

// Zero-initialised, the summary changes nothing: --init-from a model without it starts
// from that model's outputs.
TEST(DecoderCache, FreshObjectSummaryIsANoOp) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(8);
  CofsModel plain(cache_config(false, 2));
  CofsModel m(cache_config(false, 2, true));
  copy_shared_parameters(m, plain);
  m->eval();
  plain->eval();
  const ModelInput in = random_input(m->config(), 2, 3, 9);
  auto a = m->forward(in), b = plain->forward(in);
  EXPECT_TRUE(torch::equal(a.cls_logits, b.cls_logits));
  EXPECT_TRUE(torch::equal(a.mix_params, b.mix_params));
}

}  // namespace
}  // namespace cofs
