// Batches: padding, and the masking statistics of the condition (ratio drawn per sequence).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "train/batch.h"

namespace cofs {
namespace {

RoomTokens room(int k, int m) {
  RoomTokens t;
  for (int j = 0; j < k; ++j) {
    t.cls.push_back(j % 3);
    for (int a = 0; a < 7; ++a) t.val.push_back(0.1f * static_cast<float>(a));
  }
  t.floor.assign(static_cast<size_t>(m * m), 1.0f);
  return t;
}

// (B, K x 8) masked flags of the condition in sequence order: per object its class,
// then its seven values.
torch::Tensor masked_flags(const ModelInput& in, const ModelConfig& c) {
  return torch::cat({(in.cond_cls == c.mask_token()).unsqueeze(-1), in.cond_masked}, -1)
      .view({in.cond_cls.size(0), -1});
}

TEST(Batch, PaddingAndShapes) {
  ModelConfig c;
  c.max_objects = 6;
  const RoomTokens a = room(2, c.mask_size), b = room(5, c.mask_size);
  std::mt19937_64 rng(1);
  const ModelInput in = make_batch({&a, &b}, c, {0.0, 0.0}, rng, torch::kCPU);
  EXPECT_EQ(in.seq_cls.sizes(), torch::IntArrayRef({2, 5}));
  EXPECT_EQ(in.n_objects[0].item<int64_t>(), 2);
  EXPECT_EQ(in.n_objects[1].item<int64_t>(), 5);
  // Ratio 0: nothing of the real objects is masked; padding stays masked.
  EXPECT_EQ(in.cond_cls[0][1].item<int64_t>(), 1);
  EXPECT_EQ(in.cond_cls[0][3].item<int64_t>(), c.mask_token());
  EXPECT_FALSE(in.cond_masked[1][4][6].item<bool>());
  const RoomTokens big = room(7, c.mask_size);
  EXPECT_THROW(make_batch({&big}, c, {}, rng, torch::kCPU), c10::Error);
}

TEST(Batch, MaskingRatioIsDrawnPerSequence) {
  ModelConfig c;
  c.max_objects = 13;
  const RoomTokens r = room(13, c.mask_size);
  std::vector<const RoomTokens*> rooms(400, &r);
  std::mt19937_64 rng(7);
  const ModelInput in = make_batch(rooms, c, {0.0, 1.0}, rng, torch::kCPU);
  auto masked = masked_flags(in, c).to(torch::kFloat).mean(1);  // per-sequence masked share (B)
  // Uniform ratio on [0, 1]: mean 1/2, spread like U(0, 1) (std 0.289), extremes reached.
  EXPECT_NEAR(masked.mean().item<double>(), 0.5, 0.05);
  EXPECT_NEAR(masked.std().item<double>(), 0.289, 0.04);
  EXPECT_LT(masked.min().item<double>(), 0.08);
  EXPECT_GT(masked.max().item<double>(), 0.92);
  // A fixed 15% ratio (the ablation the supplement warns about) masks 15% everywhere.
  const ModelInput f = make_batch(rooms, c, {0.15, 0.15}, rng, torch::kCPU);
  auto fm = f.cond_masked.to(torch::kFloat).view({400, -1}).mean(1);
  EXPECT_NEAR(fm.mean().item<double>(), 0.15, 0.01);
  EXPECT_LT(fm.std().item<double>(), 0.05);
}

TEST(Batch, PrefixMaskingShowsATokenPrefixAndMasksTheRest) {
  ModelConfig c;
  c.max_objects = 6;
  const RoomTokens r = room(5, c.mask_size);
  std::vector<const RoomTokens*> rooms(300, &r);
  std::mt19937_64 rng(11);
  const ModelInput in = make_batch(rooms, c, {0.0, 1.0, 1.0}, rng, torch::kCPU);
  auto masked = masked_flags(in, c);  // (B, 5 x 8)
  int64_t all_visible = 0, all_masked = 0;
  for (int64_t i = 0; i < 300; ++i) {
    auto row = masked[i];
    const int64_t visible = (~row).sum().item<int64_t>();
    // Monotone: exactly the first `visible` tokens are shown.
    EXPECT_FALSE(row.narrow(0, 0, visible).any().item<bool>()) << "sequence " << i;
    EXPECT_TRUE(row.narrow(0, visible, 40 - visible).all().item<bool>()) << "sequence " << i;
    all_visible += visible == 40 ? 1 : 0;
    all_masked += visible == 0 ? 1 : 0;
  }
  // The cut is uniform on [0, 40]: both ends occur (about 7 of 300 each).
  EXPECT_GT(all_visible, 0);
  EXPECT_GT(all_masked, 0);
  // Share 0 leaves the paper's masking and its random draws unchanged.
  std::mt19937_64 a(5), b(5);
  const ModelInput p = make_batch(rooms, c, {0.0, 1.0}, a, torch::kCPU);
  const ModelInput q = make_batch(rooms, c, {0.0, 1.0, 0.0}, b, torch::kCPU);
  EXPECT_TRUE(torch::equal(p.cond_masked, q.cond_masked));
  EXPECT_TRUE(torch::equal(p.cond_cls, q.cond_cls));
}

// With another attribute order the prefix is one in the decoder's order (the order the
// sampler fills C in): sizes and yaw come before the translation.
TEST(Batch, PrefixMaskingFollowsTheDecoderAttributeOrder) {
  ModelConfig c;
  c.max_objects = 6;
  c.attribute_order = "size,angle,translation";
  const auto tokens = c.decoder_tokens();
  const RoomTokens r = room(5, c.mask_size);
  std::vector<const RoomTokens*> rooms(300, &r);
  std::mt19937_64 rng(11);
  const ModelInput in = make_batch(rooms, c, {0.0, 1.0, 1.0}, rng, torch::kCPU);
  auto fixed_order = masked_flags(in, c).view({300, 5, 8});  // (B, 5, 8), tokens in the fixed order
  auto decoder_order =
      fixed_order.index_select(2, torch::tensor(std::vector<int64_t>(tokens.begin(), tokens.end())))
          .reshape({300, 40});  // (B, 5 x 8) in the decoder's order
  int64_t size_shown_position_hidden = 0;
  for (int64_t i = 0; i < 300; ++i) {
    auto row = decoder_order[i];
    const int64_t visible = (~row).sum().item<int64_t>();
    EXPECT_FALSE(row.narrow(0, 0, visible).any().item<bool>()) << "sequence " << i;
    EXPECT_TRUE(row.narrow(0, visible, 40 - visible).all().item<bool>()) << "sequence " << i;
    for (int64_t j = 0; j < 5; ++j) {
      const auto o = fixed_order[i][j];
      if (!o[1 + kSx].item<bool>() && o[1 + kTx].item<bool>()) ++size_shown_position_hidden;
    }
  }
  EXPECT_GT(size_shown_position_hidden, 0);
}

TEST(Batch, DequantizeMovesValuesByAtMostTheGivenBins) {
  RoomTokens t = room(4, 8);
  t.val[0] = 1.0f;
  t.val[1] = -1.0f;
  const RoomTokens before = t;
  std::mt19937_64 rng(3);
  dequantize(t, 1.0, 1.0, rng);
  const double w = 2.0 / 255.0;
  double max_move = 0;
  for (size_t i = 0; i < t.val.size(); ++i) {
    const double d = std::abs(t.val[i] - before.val[i]);
    EXPECT_LE(d, w + 1e-6);
    EXPECT_GE(t.val[i], -1.0f);
    EXPECT_LE(t.val[i], 1.0f);
    max_move = std::max(max_move, d);
  }
  EXPECT_GT(max_move, 0.3 * w);  // it does move them
  EXPECT_EQ(t.cls, before.cls);
  RoomTokens u = before;
  dequantize(u, 0.0, 0.0, rng);  // 0: the paper, untouched
  EXPECT_EQ(u.val, before.val);
}

// Object orders: share 0 is the paper's random permutation (and draws exactly what a
// plain shuffle draws); share 1 always puts the largest footprint first; 0.5 about half.
TEST(Batch, SizeOrderShareSortsThatShareOfSequencesLargestFirst) {
  Layout l;
  const float halves[5][2] = {
      {0.2f, 0.2f}, {1.0f, 1.1f}, {0.3f, 0.25f}, {0.6f, 0.3f}, {0.2f, 0.2f}};
  for (const auto& h : halves) {
    Object o;
    o.label = "x";
    o.half_size = {h[0], 0.4f, h[1]};
    l.objects.push_back(o);
  }
  auto sorted = [&](const std::vector<int>& order) {
    for (size_t i = 1; i < order.size(); ++i) {
      const auto& a = l.objects[static_cast<size_t>(order[i - 1])].half_size;
      const auto& b = l.objects[static_cast<size_t>(order[i])].half_size;
      if (a.x * a.z < b.x * b.z) return false;
    }
    return true;
  };
  std::mt19937_64 r0(9), ref(9);
  std::vector<int> plain(5);
  std::iota(plain.begin(), plain.end(), 0);
  std::shuffle(plain.begin(), plain.end(), ref);
  EXPECT_EQ(draw_object_order(l, 0.0, r0), plain);
  EXPECT_EQ(r0(), ref());  // no extra draw: runs without the option keep their stream

  std::mt19937_64 rng(4);
  int n_sorted = 0, first_is_small_a = 0, first_is_small_b = 0;
  for (int i = 0; i < 400; ++i) {
    const auto order = draw_object_order(l, 1.0, rng);
    ASSERT_TRUE(sorted(order));
    EXPECT_EQ(order[0], 1);
    EXPECT_EQ(order[1], 3);
    // The two equal footprints (objects 0 and 4) keep a random order between them.
    (order[3] == 0 ? first_is_small_a : first_is_small_b) += 1;
    n_sorted += sorted(draw_object_order(l, 0.5, rng)) ? 1 : 0;
  }
  EXPECT_GT(first_is_small_a, 120);
  EXPECT_GT(first_is_small_b, 120);
  // Share 0.5: 200 sorted by the option, plus random orders that happen to be sorted
  // (2 of the 120 permutations: about 3 more).
  EXPECT_GT(n_sorted, 160);
  EXPECT_LT(n_sorted, 245);
}

}  // namespace
}  // namespace cofs
