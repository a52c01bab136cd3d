// The occupancy input (model/occupancy.h): the soft footprint raster against the
// geometry of layout/geometry.h (corners, rotation, area), the scene of C's fixed
// footprints, the config's frame, that a new occupancy input is a no-op until it trains,
// and that it is causal and reaches object j from objects 0..j-1 only.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "layout/geometry.h"
#include "model/cofs_model.h"
#include "model/occupancy.h"
#include "model/tokenizer.h"
#include "model_fixtures.h"
#include "test_util.h"

namespace cofs {
namespace {

Tokenizer frame_tokenizer() {
  Tokenizer t;
  t.bounds.lo = {-3.0f, 0.0f, -3.0f, 0.05f, 0.05f, 0.05f, static_cast<float>(-M_PI)};
  t.bounds.hi = {3.0f, 3.0f, 3.0f, 1.5f, 1.5f, 1.5f, static_cast<float>(M_PI)};
  t.room_side = 3.1f;
  t.mask_size = 64;
  return t;
}

ModelConfig occupancy_config() {
  ModelConfig c = test::tiny_model_config();
  c.mask_size = 64;
  c.occupancy = true;
  c.occupancy_frame = frame_tokenizer().occupancy_frame();
  return c;
}

// Normalised values (7) of an object, as the tokenizer writes them.
torch::Tensor values_of(const Object& o, const Tokenizer& t) {
  const AttrValues v = attr_values(o);
  std::vector<float> n;
  for (int a = 0; a < kNumAttrs; ++a) n.push_back(t.bounds.normalize(a, v[static_cast<size_t>(a)]));
  return torch::tensor(n);
}

bool inside(const Footprint& f, Vec2 p) {  // convex, counter-clockwise
  for (size_t i = 0; i < 4; ++i) {
    const Vec2 a = f[i], b = f[(i + 1) % 4];
    if ((b.x - a.x) * (p.z - a.z) - (b.z - a.z) * (p.x - a.x) < 0) return false;
  }
  return true;
}

TEST(Occupancy, CoverageIsTheFootprintInTheFloorMaskFrame) {
  const Tokenizer t = frame_tokenizer();
  const ModelConfig c = occupancy_config();
  const double side = t.room_side, pixel = 2 * side / 64;
  for (double yaw : {0.0, M_PI / 2, -M_PI / 2, M_PI, 0.4, -2.1}) {
    Object o;
    o.position = {0.7f, 0.4f, -1.1f};
    o.half_size = {1.0f, 0.4f, 0.3f};
    o.yaw = static_cast<float>(yaw);
    auto cov = footprint_coverage(values_of(o, t), c);  // (64, 64)
    ASSERT_EQ(cov.sizes(), (std::vector<int64_t>{64, 64}));
    auto a = cov.accessor<float, 2>();
    const Footprint f = footprint(o);
    int full = 0, empty_wrong = 0, full_wrong = 0;
    for (int r = 0; r < 64; ++r) {
      for (int col = 0; col < 64; ++col) {
        const Vec2 p{-side + (col + 0.5) * pixel, -side + (r + 0.5) * pixel};
        if (a[r][col] == 1.0f) {
          ++full;
          full_wrong += !inside(f, p);
        } else if (a[r][col] == 0.0f) {
          empty_wrong += inside(f, p);
        }
      }
    }
    EXPECT_EQ(full_wrong, 0) << "yaw " << yaw;
    EXPECT_EQ(empty_wrong, 0) << "yaw " << yaw;
    EXPECT_GT(full, 40) << "yaw " << yaw;
    const double area = cov.sum().item<double>() * pixel * pixel;
    EXPECT_NEAR(area, footprint_area(o), 0.12 * footprint_area(o)) << "yaw " << yaw;
  }
}

TEST(Occupancy, PrefixIsTheUnionOfTheObjectsBefore) {
  const ModelConfig c = occupancy_config();
  torch::manual_seed(1);
  auto val = torch::rand({2, 3, 7}) * 1.6 - 0.8;  // (B, K, 7)
  auto cov = footprint_coverage(val, c);          // (2, 3, 64, 64)
  auto pre = prefix_occupancy(val, 0, 3, c);      // (2, 4, 64, 64)
  EXPECT_EQ(pre.select(1, 0).abs().max().item<float>(), 0.0f);
  EXPECT_TRUE(torch::equal(pre.select(1, 1), cov.select(1, 0)));
  EXPECT_TRUE(torch::equal(
      pre.select(1, 3),
      torch::maximum(torch::maximum(cov.select(1, 0), cov.select(1, 1)), cov.select(1, 2))));
  EXPECT_TRUE(torch::equal(prefix_occupancy(val, 2, 2, c).select(1, 0), pre.select(1, 2)));
}

TEST(Occupancy, FloorPrefixLeavesCeilingObjectsOut) {
  ModelConfig c = occupancy_config();
  c.class_overhead.assign(static_cast<size_t>(c.n_classes), 0);
  c.class_overhead[1] = 1;  // class 1 hangs from the ceiling
  torch::manual_seed(3);
  auto val = torch::rand({2, 3, 7}) * 1.6 - 0.8;              // (B, K, 7)
  auto cls = torch::tensor({0, 1, 0, 2, 2, 2}).view({2, 3});  // (B, K)
  auto cov = footprint_coverage(val, c);                      // (2, 3, 64, 64)
  auto pre = prefix_floor_occupancy(cls, val, 0, 3, c);       // (2, 4, 64, 64)
  ASSERT_EQ(pre.sizes(), (std::vector<int64_t>{2, 4, 64, 64}));
  EXPECT_EQ(pre.select(1, 0).abs().max().item<float>(), 0.0f);
  // Layout 0: objects 0 and 2 on the floor, object 1 overhead.
  EXPECT_TRUE(torch::equal(pre[0][2], cov[0][0]));
  EXPECT_TRUE(torch::equal(pre[0][3], torch::maximum(cov[0][0], cov[0][2])));
  // Layout 1: every object on the floor, as prefix_occupancy has it.
  EXPECT_TRUE(torch::equal(pre[1], prefix_occupancy(val, 0, 3, c)[1]));
  // A window [j0, j1] is the same slice of the whole.
  EXPECT_TRUE(torch::equal(prefix_floor_occupancy(cls, val, 2, 3, c), pre.narrow(1, 2, 2)));
  // Without overhead classes it is prefix_occupancy.
  c.class_overhead.clear();
  EXPECT_TRUE(
      torch::equal(prefix_floor_occupancy(cls, val, 0, 3, c), prefix_occupancy(val, 0, 3, c)));
}

TEST(Occupancy, SceneHoldsTheFloorAndTheFootprintsCFixes) {
  const ModelConfig c = occupancy_config();
  torch::manual_seed(2);
  auto floor = torch::rand({2, 1, 64, 64});
  auto val = torch::rand({2, 3, 7}) * 1.6 - 0.8;
  auto masked = torch::zeros({2, 3, 7}, torch::kBool);
  masked.select(0, 0).select(0, 1).select(0, kSz).fill_(true);  // row 0, object 1: footprint open
  masked.select(0, 0).select(0, 2).select(0, kTy).fill_(true);  // height open: still fixed
  auto n = torch::tensor({3, 1}, torch::kLong);                 // row 1: objects 1, 2 padding
  auto scene = occupancy_scene(floor, val, masked, n, c);       // (2, 2, 64, 64)
  auto cov = footprint_coverage(val, c);
  EXPECT_TRUE(torch::equal(scene.select(1, 0), floor.select(1, 0)));
  EXPECT_TRUE(torch::equal(scene[0][1], torch::maximum(cov[0][0], cov[0][2])));
  EXPECT_TRUE(torch::equal(scene[1][1], cov[1][0]));
}

TEST(Occupancy, ConfigNeedsAFrameAndKeepsIt) {
  ModelConfig c = test::tiny_model_config();
  c.occupancy = true;  // without a frame
  test::expect_input_error([&] { c.validate(); }, "occupancy_frame");
  c.occupancy_frame = frame_tokenizer().occupancy_frame();
  c.validate();
  const ModelConfig back = ModelConfig::from_json(c.to_json(), "x");
  EXPECT_TRUE(back.occupancy);
  EXPECT_EQ(back.occupancy_frame, c.occupancy_frame);
  c.occupancy_frame[9] = c.occupancy_frame[8];  // yaw hi == lo
  EXPECT_THROW(c.validate(), InputError);
  c.occupancy_frame[9] = std::nan("");
  EXPECT_THROW(c.validate(), InputError);
}

// Zero last layer: the same outputs as the model without the input; then it trains.
TEST(Occupancy, StartsAsANoOpAndTrains) {
  torch::manual_seed(3);
  ModelConfig plain = occupancy_config();
  plain.occupancy = false;
  CofsModel a(plain), b(occupancy_config());
  {
    torch::NoGradGuard no_grad;
    auto from = a->named_parameters();
    for (auto& p : b->named_parameters()) {
      if (const auto* t = from.find(p.key())) p.value().copy_(*t);
    }
    auto bufs = a->named_buffers();
    for (auto& p : b->named_buffers()) {
      if (const auto* t = bufs.find(p.key())) p.value().copy_(*t);
    }
  }
  a->eval();
  b->eval();
  ModelInput in = test::random_model_input(plain, 2, 3);
  {
    torch::NoGradGuard no_grad;
    EXPECT_TRUE(torch::allclose(a->forward(in).mix_params, b->forward(in).mix_params));
  }
  b->train();
  b->token_nll(b->forward(in), in).sum().backward();
  EXPECT_GT(b->occupancy->out->weight.grad().abs().sum().item<double>(), 0.0);
}

// With trained (here random) weights, moving object 1 changes object 2's decoder inputs
// and every later one, through the raster, and nothing before position 16 (object 1's
// yaw is read at 16); C's fixed footprints reach every position.
TEST(Occupancy, IsCausalAndReachesTheLaterObjects) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(4);
  const ModelConfig c = occupancy_config();
  CofsModel m(c);
  m->occupancy->out->weight.normal_(0.0, 0.05);
  m->eval();
  ModelInput in = test::random_model_input(c, 2, 3);
  in.n_objects.fill_(3);
  in.cond_masked.fill_(true);
  for (int64_t j : {0, 1}) {           // two small objects apart: object 1 shows in the union
    auto v = in.seq_val.select(1, j);  // (B, 7)
    v.select(1, kTx).fill_(j == 0 ? -0.6 : 0.5);
    v.select(1, kTz).fill_(j == 0 ? -0.6 : 0.5);
    v.select(1, kSx).fill_(-0.5);
    v.select(1, kSz).fill_(-0.7);
    v.select(1, kYaw).fill_(0.0);
  }
  const int64_t s = 3 * kTokensPerObject + 1;
  auto base = m->decoder_inputs(in.seq_cls, in.seq_val, 0, s, m->occupancy_scene(in));
  ModelInput moved = in;
  moved.seq_val = in.seq_val.clone();
  moved.seq_val.select(1, 1).select(1, kYaw).fill_(0.25);  // object 1 turned by 45 degrees
  auto after = m->decoder_inputs(moved.seq_cls, moved.seq_val, 0, s, m->occupancy_scene(moved));
  EXPECT_TRUE(torch::equal(base.narrow(1, 0, 16), after.narrow(1, 0, 16)));
  for (int64_t p = 17; p < s; ++p) {  // 17..: they read unchanged tokens, but see the raster
    EXPECT_GT((base.select(1, p) - after.select(1, p)).abs().max().item<double>(), 1e-6) << p;
  }
  ModelInput fixed = in;
  fixed.cond_masked = in.cond_masked.clone();
  fixed.cond_masked.select(1, 2).fill_(false);  // C fixes object 2
  auto with_c = m->decoder_inputs(in.seq_cls, in.seq_val, 0, s, m->occupancy_scene(fixed));
  EXPECT_GT((with_c.select(1, 0) - base.select(1, 0)).abs().max().item<double>(), 1e-6);
}

}  // namespace
}  // namespace cofs
