// The yaw fit (model/angle_fit.h): its config; its gaps against the exact floor-plan
// geometry (layout/geometry.h: ray_distance_to_boundary) on the network's own floor mask of
// an L-shaped room; its penalty (zero for the back to the nearest wall, positive for a side
// or the front to it, and for a footprint off the floor); that it moves mass between the yaw
// mixture's components by their means, and that the loss reaches its scale and gate; the
// overlap with the objects drawn before (angle_fit_overlap); and that the training heads and
// the sampler's head give the same yaw parameters.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "layout/geometry.h"
#include "layout/layout.h"
#include "layout/room_type.h"
#include "model/angle_fit.h"
#include "model/cofs_model.h"
#include "model/mixture.h"
#include "model_fixtures.h"
#include "render/floor_mask.h"
#include "test_util.h"

namespace cofs {
namespace {

constexpr double kSide = 3.1;  // the floor mask's half-side (m)

ModelConfig fit_config() {
  ModelConfig c = test::tiny_model_config();
  c.mask_size = 64;
  c.occupancy = true;
  // tx, tz in [-3, 3] m, half sizes in [0.1, 1.5] m, yaw in [-pi, pi].
  c.occupancy_frame = {-3, 3, -3, 3, 0.1, 1.5, 0.1, 1.5, -M_PI, M_PI, kSide};
  c.angle_fit = true;
  return c;
}

float norm(double v, double lo, double hi) {
  return static_cast<float>((v - lo) / (hi - lo) * 2 - 1);
}

// Values (7) of an object at (x, z) with half sizes (hx, hz), normalised in fit_config's frame.
std::vector<float> values(double x, double z, double hx, double hz) {
  return {norm(x, -3, 3), 0.0f, norm(z, -3, 3), norm(hx, 0.1, 1.5), 0.0f, norm(hz, 0.1, 1.5), 0.0f};
}

// An L: 5 x 4 m less a 2 x 2 m corner, in the centred frame.
FloorPlan l_room() {
  return FloorPlan::from_points({{-2.5, -2}, {2.5, -2}, {2.5, 0}, {0.5, 0}, {0.5, 2}, {-2.5, 2}});
}

torch::Tensor mask_of(const FloorPlan& f, int64_t n) {
  const auto m = floor_mask_input(f, static_cast<float>(kSide), 64);
  return torch::tensor(m).view({1, 1, 64, 64}).expand({n, 1, 64, 64}).contiguous();
}

TEST(AngleFit, ConfigNeedsOccupancyAndThePapersOrder) {
  ModelConfig c = fit_config();
  c.validate();
  EXPECT_TRUE(ModelConfig::from_json(c.to_json(), "x").angle_fit);
  EXPECT_FALSE(ModelConfig{}.angle_fit);  // off by default: the paper's head
  c.occupancy = false;
  c.occupancy_frame.clear();
  test::expect_input_error([&] { c.validate(); }, "occupancy");
  c = fit_config();
  c.attribute_order = "angle,translation,size";  // the yaw before the footprint it reads
  test::expect_input_error([&] { c.validate(); }, "attribute_order");
  c.set("angle_fit", "false");
  c.validate();
}

// The gaps along the back, front, right and left agree with the exact ray distances to the
// floor plan's boundary less the half sizes, within 1.5 pixels of the 64 mask (the mask's
// 0.5 contour is within half a pixel of the wall, further along a ray that meets it at a
// slant), for objects anywhere in an L-shaped room at any yaw.
TEST(AngleFit, GapsMatchTheFloorPlansRayDistances) {
  const FloorPlan f = l_room();
  const ModelConfig c = fit_config();
  torch::manual_seed(3);
  std::vector<float> vals, yaws;
  std::vector<std::array<double, 4>> want;
  int n = 0;
  while (n < 40) {
    const double x = -2.4 + 4.8 * torch::rand({1}).item<double>();
    const double z = -1.9 + 3.8 * torch::rand({1}).item<double>();
    if (!f.contains({x, z})) continue;
    const double hx = 0.2 + 0.8 * torch::rand({1}).item<double>();
    const double hz = 0.2 + 0.4 * torch::rand({1}).item<double>();
    const double yaw = -M_PI + 2 * M_PI * torch::rand({1}).item<double>();
    const auto v = values(x, z, hx, hz);
    vals.insert(vals.end(), v.begin(), v.end());
    yaws.push_back(static_cast<float>(yaw));
    const Vec2 fr = front_direction(yaw), r{fr.z, -fr.x};
    auto ray = [&](Vec2 d) { return ray_distance_to_boundary(f, {x, z}, d); };
    // A ray through the L's inner corner (0.5, 0) or within a pixel of it meets the
    // raster's rounded corner, not the plan's: its expected gap is left out (NaN).
    auto graze = [&](Vec2 d) {
      const double t = std::clamp((0.5 - x) * d.x + (0.0 - z) * d.z, 0.0, ray(d));
      return std::hypot(x + t * d.x - 0.5, z + t * d.z) < 2 * kSide / 64;
    };
    auto gap = [&](Vec2 d, double half) { return graze(d) ? NAN : ray(d) - half; };
    want.push_back({gap({-fr.x, -fr.z}, hz), gap(fr, hz), gap(r, hx), gap({-r.x, -r.z}, hx)});
    ++n;
  }
  auto g =
      wall_gaps(mask_of(f, n), torch::tensor(vals).view({n, 7}), torch::tensor(yaws).view({n, 1}),
                c);  // (N, 1, 4)
  ASSERT_EQ(g.sizes(), (std::vector<int64_t>{n, 1, 4}));
  const double pixel = 2 * kSide / 64, tolerance = 1.5 * pixel;
  int checked = 0;
  for (int i = 0; i < n; ++i) {
    for (int s = 0; s < 4; ++s) {
      if (std::isnan(want[static_cast<size_t>(i)][static_cast<size_t>(s)])) continue;
      ++checked;
      EXPECT_NEAR(g[i][0][s].item<double>(), want[static_cast<size_t>(i)][static_cast<size_t>(s)],
                  tolerance)
          << "object " << i << " side " << s;
    }
  }
  EXPECT_GT(checked, 150);
}

// A 2 m wide, 0.6 m deep wardrobe with its centre 0.3 m from the room's west wall (x = -2.5):
// its back to that wall (yaw pi / 2: front +x) costs nothing; a side to it (yaw 0: it pokes
// 0.7 m through the wall) or its front (yaw -pi / 2) cost the most.
TEST(AngleFit, PenaltyFavoursTheBackToTheNearestWall) {
  const FloorPlan f = l_room();
  const ModelConfig c = fit_config();
  auto v = torch::tensor(values(-2.2, 1.0, 1.0, 0.3)).view({1, 7});
  auto yaw = torch::tensor({static_cast<float>(M_PI / 2), 0.0f, static_cast<float>(-M_PI / 2),
                            static_cast<float>(M_PI)})
                 .view({1, 4});
  auto p = angle_fit_penalty(wall_gaps(mask_of(f, 1), v, yaw, c)).squeeze(0);  // (4)
  EXPECT_LT(p[0].item<double>(), 0.5) << p;  // back to the wall: within the 0.05 m tolerance
  for (int i = 1; i < 4; ++i) EXPECT_GT(p[i].item<double>(), 5.0) << p;
  EXPECT_NEAR(p[2].item<double>(), kAngleFitMax, 1e-6) << p;  // front to the wall
  // The gaps' tolerance and units: a back 0.25 m further than the nearest side costs 2.
  auto gaps = torch::tensor({0.25f, 1.0f, 0.0f, 2.0f}).view({1, 4});
  EXPECT_NEAR(angle_fit_penalty(gaps).item<double>(), 2.0, 1e-5);
  // Back at a wall, a side 0.3 m through another: the side is the nearer (2.5) and out (3).
  auto off = torch::tensor({0.0f, 1.0f, -0.3f, 2.0f}).view({1, 4});
  EXPECT_NEAR(angle_fit_penalty(off).item<double>(), 5.5, 1e-5);
}

// A floor shared by the objects of its room (G masks for N = G R objects, object i on floor
// i / R, as the training heads pass a batch) gives the gaps of one mask per object, exactly;
// G that does not divide N is refused.
TEST(AngleFit, SharedFloorsGiveTheGapsOfOneMaskPerObject) {
  const ModelConfig c = fit_config();
  const FloorPlan rect = FloorPlan::from_points({{-1.5, -1}, {1.5, -1}, {1.5, 1}, {-1.5, 1}});
  auto floors = torch::cat({mask_of(l_room(), 1), mask_of(rect, 1)}, 0);  // (2, 1, 64, 64)
  const int64_t r = 3, n = 2 * r;
  torch::manual_seed(4);
  auto val = torch::rand({n, 7}) - 0.5;             // (N, 7): centres within 1.5 m of the middle
  auto yaw = (torch::rand({n, 2}) * 2 - 1) * M_PI;  // (N, 2)
  auto shared = wall_gaps(floors, val, yaw, c);     // (N, 2, 4)
  auto own = wall_gaps(floors.repeat_interleave(r, 0), val, yaw, c);
  ASSERT_EQ(shared.sizes(), (std::vector<int64_t>{n, 2, 4}));
  EXPECT_TRUE(torch::equal(shared, own));
  // The two rooms differ: the same object reads other gaps on the other floor.
  EXPECT_FALSE(torch::equal(wall_gaps(floors.narrow(0, 0, 1), val, yaw, c), own));
  EXPECT_THROW(wall_gaps(floors, val.narrow(0, 0, 5), yaw.narrow(0, 0, 5), c), c10::Error);
}

// Two components of equal weight, one at the back-to-the-wall yaw and one a quarter turn off:
// the fit moves the mass to the first by exactly weight * penalty in logits, leaves the means
// and scales alone, and the loss of the first yaw reaches its scale and gate.
TEST(AngleFit, MovesMassToTheComponentWhoseMeanFaces) {
  const FloorPlan f = l_room();
  ModelConfig c = fit_config();
  c.n_mixtures = 2;
  torch::manual_seed(1);
  AngleFit fit(c);
  const int64_t mc = c.mixture_components();
  ASSERT_EQ(mc, 2);
  auto params = torch::zeros({1, 3 * mc});
  params[0][mc] = norm(M_PI / 2, -M_PI, M_PI);  // component 0: yaw pi / 2 (back to the wall)
  params[0][mc + 1] = norm(0.0, -M_PI, M_PI);   // component 1: yaw 0 (a side through it)
  params.narrow(1, 2 * mc, mc).fill_(-4.0);     // narrow logistics
  auto h = torch::zeros({1, c.d_model});
  auto v = torch::tensor(values(-2.2, 1.0, 1.0, 0.3)).view({1, 7});
  auto floor = mask_of(f, 1);
  auto out = fit->forward(h, params, floor, v);
  auto pen = angle_fit_penalty(
      wall_gaps(floor, v, frame_denormalize(params.narrow(1, mc, mc), kYaw, c), c));  // (1, 2)
  EXPECT_TRUE(torch::allclose(out.narrow(1, 0, mc), -pen, 1e-5, 1e-5)) << out << pen;
  EXPECT_TRUE(torch::equal(out.narrow(1, mc, 2 * mc), params.narrow(1, mc, 2 * mc)));
  EXPECT_GT((out[0][0] - out[0][1]).item<double>(), 5.0);
  {
    torch::NoGradGuard no_grad;
    fit->scale.zero_();
  }
  EXPECT_TRUE(torch::equal(fit->forward(h, params, floor, v), params));  // weight 0: the head's own
  {
    torch::NoGradGuard no_grad;
    fit->scale.fill_(0.5);
  }
  auto x = torch::tensor({params[0][mc].item<float>()});
  mixture_nll(fit->forward(h, params, floor, v), x).sum().backward();
  ASSERT_TRUE(fit->scale.grad().defined());
  EXPECT_LT(fit->scale.grad().item<double>(), 0.0);  // a larger weight makes the yaw likelier
  EXPECT_GT(fit->gate->bias.grad().abs().item<double>(), 0.0);
}

// angle_fit_overlap: the area a turned footprint covers of the objects drawn before it. A
// 2 x 1 m table at the origin; a 2 x 0.6 m object centred 1.5 m along x covers 0.5 x 0.6 m
// of it at yaw 0 and none turned a quarter; the penalty adds the area in 0.05 m^2 units.
TEST(AngleFit, OverlapCountsTheAreaOverEarlierObjects) {
  ModelConfig c = fit_config();
  c.angle_fit_overlap = true;
  c.validate();
  EXPECT_TRUE(ModelConfig::from_json(c.to_json(), "x").angle_fit_overlap);
  auto table = torch::tensor(values(0.0, 0.0, 1.0, 0.5)).view({1, 1, 7});
  auto other = torch::tensor(values(1.5, 0.0, 1.0, 0.3)).view({1, 1, 7});
  auto seq_val = torch::cat({table, other}, 1);  // (1, 2, 7)
  auto seq_cls = torch::zeros({1, 2}, torch::kLong);
  auto floors = angle_fit_floor(mask_of(l_room(), 1), seq_cls, seq_val, 0, 1, c);  // (2, 2, m, m)
  ASSERT_EQ(floors.sizes(), (std::vector<int64_t>{2, 2, 64, 64}));
  EXPECT_EQ(floors.select(1, 1)[0].sum().item<double>(), 0.0);  // nothing before the first
  auto yaw =
      torch::tensor({0.0f, static_cast<float>(M_PI / 2), static_cast<float>(M_PI)}).view({1, 3});
  auto area = footprint_overlap(floors.narrow(0, 1, 1).narrow(1, 1, 1), seq_val.select(1, 1), yaw,
                                c);  // (1, 3)
  EXPECT_NEAR(area[0][0].item<double>(), 0.30, 0.04) << area;
  EXPECT_NEAR(area[0][1].item<double>(), 0.0, 1e-6) << area;
  EXPECT_NEAR(area[0][2].item<double>(), 0.30, 0.04) << area;  // a half turn: the same footprint
  EXPECT_TRUE(torch::allclose(overlap_penalty(area), area / kFitOverlapUnit, 1e-5, 1e-5));
  EXPECT_NEAR(overlap_penalty(torch::full({1}, 10.0)).item<double>(), kAngleFitMax, 1e-6);
  // A ceiling class (class_overhead) or no class reads no occupancy: a lamp over a table.
  c.class_overhead.assign(static_cast<size_t>(c.n_classes), 0);
  c.class_overhead[1] = 1;
  auto lamp_cls = torch::tensor({0, 1}, torch::kLong).view({1, 2});
  auto lamp = angle_fit_floor(mask_of(l_room(), 1), lamp_cls, seq_val, 1, 2, c);  // (2, 2, m, m)
  EXPECT_EQ(lamp.select(1, 1).sum().item<double>(), 0.0);  // object 1 a lamp; 2 past K'
  EXPECT_TRUE(torch::equal(lamp.select(1, 0), floors.select(1, 0)));
  // The overlap's own weight starts at 1 and changes the logits only where it covers.
  AngleFit fit(c);
  ASSERT_TRUE(fit->overlap_gate);
  EXPECT_NEAR(fit->overlap_weight(torch::zeros({1, c.d_model})).item<double>(), 1.0, 1e-6);
  c.angle_fit = false;
  test::expect_input_error([&] { c.validate(); }, "angle_fit_overlap");
}

// forward()'s yaw parameters (the training heads, all objects at once) equal the sampler's
// head on the decoder state at each object's yaw slot with the floor and the object's values
// (with angle_fit_overlap: and the objects before it, angle_fit_floor).
void expect_heads_agree(bool overlap, bool walls = false) {
  torch::NoGradGuard no_grad;
  ModelConfig c = fit_config();
  c.mask_size = 64;
  c.angle_fit_overlap = overlap;
  if (walls) {  // the wall part for the even classes only
    c.angle_fit_walls = "wall_standing";
    for (int i = 0; i < c.n_classes; ++i) c.angle_fit_wall_classes.push_back(i % 2 == 0);
    c.validate();
  }
  torch::manual_seed(2);
  CofsModel m(c);
  m->eval();
  const int64_t b = 2, k = 3;
  ModelInput in;
  in.floor = mask_of(l_room(), b);
  in.seq_cls = torch::randint(0, c.n_classes, {b, k}, torch::kLong);
  in.seq_val = torch::rand({b, k, 7}) * 2 - 1;
  in.cond_cls = torch::full_like(in.seq_cls, c.mask_token());
  in.cond_val = in.seq_val.clone();
  in.cond_masked = torch::ones({b, k, 7}, torch::kBool);
  in.n_objects = torch::full({b}, k, torch::kLong);
  const ModelOutput out = m->forward(in);
  auto [memory, mask] = m->encode(in);
  auto h = m->decode(memory, mask, in.seq_cls, in.seq_val, k * kTokensPerObject + 1,
                     m->occupancy_scene(in));  // (B, S, D)
  int overlapped = 0;
  for (int64_t j = 0; j < k; ++j) {
    auto hy = h.select(1, j * kTokensPerObject + kTokensPerObject - 1);  // (B, D): the yaw slot
    auto want = out.mix_params.select(1, j).select(1, kYaw);             // (B, 3M)
    auto floor = angle_fit_floor(in.floor, in.seq_cls, in.seq_val, j, j, c);
    auto cls = in.seq_cls.select(1, j);  // (B)
    auto got = m->mixture_params(hy, kYaw, {}, {}, floor, in.seq_val.select(1, j), cls);
    EXPECT_TRUE(torch::allclose(got, want, 1e-5, 1e-5)) << "object " << j;
    auto plain = pad_mixture(m->angle_head->forward(hy), c.mixture_components());
    for (int64_t bi = 0; bi < b; ++bi) {  // the wall part moves the yaws of the wall classes
      const bool fitted = !walls || cls[bi].item<int64_t>() % 2 == 0;
      if (!fitted && overlap) continue;  // the overlap term alone: zero where nothing is near
      EXPECT_EQ(!torch::allclose(got[bi], plain[bi], 1e-3, 1e-3), fitted)
          << "object " << j << " of layout " << bi << ", class " << cls[bi].item<int64_t>();
    }
    if (overlap && j > 0) {  // the objects before it change the penalty
      auto empty = torch::cat({in.floor, torch::zeros_like(in.floor)}, 1);  // nothing before
      auto without = m->mixture_params(hy, kYaw, {}, {}, empty, in.seq_val.select(1, j), cls);
      overlapped += !torch::allclose(got, without, 1e-4, 1e-4);
    }
  }
  if (overlap) {
    EXPECT_GT(overlapped, 0);
  }
  EXPECT_THROW(m->mixture_params(h.select(1, 7), kYaw), c10::Error);  // the fit needs its inputs
}

TEST(AngleFit, TrainingAndSamplingHeadsAgree) {
  expect_heads_agree(false);
}
TEST(AngleFit, TrainingAndSamplingHeadsAgreeWithOverlap) {
  expect_heads_agree(true);
}
TEST(AngleFit, TrainingAndSamplingHeadsAgreeWithWallClasses) {
  expect_heads_agree(false, true);
  expect_heads_agree(true, true);
}

// angle_fit_walls "wall_standing": the wall part of the penalty counts only for the classes
// angle_fit_wall_classes lists; another class (or none: the end token) keeps the head's own
// yaw logits, and the fit needs the classes.
TEST(AngleFit, WallClassesLeaveTheOtherClassesToTheHead) {
  ModelConfig c = fit_config();
  c.n_mixtures = 2;
  c.angle_fit_walls = "wall_standing";
  test::expect_input_error([&] { c.validate(); }, "angle_fit_wall_classes");
  c.angle_fit_wall_classes.assign(static_cast<size_t>(c.n_classes), 0);
  c.angle_fit_wall_classes[1] = 1;
  c.validate();
  EXPECT_EQ(ModelConfig::from_json(c.to_json(), "x").angle_fit_wall_classes,
            c.angle_fit_wall_classes);
  c.angle_fit_wall_classes[0] = 2;
  test::expect_input_error([&] { c.validate(); }, "angle_fit_wall_classes[0]");
  c.angle_fit_wall_classes[0] = 0;
  c.angle_fit_walls = "beds";
  test::expect_input_error([&] { c.validate(); }, "angle_fit_walls");
  c.angle_fit_walls = "wall_standing";
  EXPECT_EQ(wall_standing_flags({"wardrobe", "dining_chair", "double_bed", "coffee_table"}),
            (std::vector<int>{1, 0, 1, 0}));

  torch::manual_seed(1);
  AngleFit fit(c);
  const int64_t mc = c.mixture_components();
  auto params = torch::zeros({1, 3 * mc});
  params[0][mc] = norm(M_PI / 2, -M_PI, M_PI);  // back to the wall
  params[0][mc + 1] = norm(0.0, -M_PI, M_PI);   // a side through it
  params.narrow(1, 2 * mc, mc).fill_(-4.0);
  auto h = torch::zeros({1, c.d_model});
  auto v = torch::tensor(values(-2.2, 1.0, 1.0, 0.3)).view({1, 7});
  auto floor = mask_of(l_room(), 1);
  auto of = [&](int64_t cls) { return fit->forward(h, params, floor, v, torch::tensor({cls})); };
  auto pen = angle_fit_penalty(
      wall_gaps(floor, v, frame_denormalize(params.narrow(1, mc, mc), kYaw, c), c));  // (1, 2)
  EXPECT_TRUE(torch::allclose(of(1).narrow(1, 0, mc), -pen, 1e-5, 1e-5));  // a wall class
  EXPECT_GT(pen.max().item<double>(), 5.0);
  EXPECT_TRUE(torch::equal(of(0), params));                     // not one: the head's own
  EXPECT_TRUE(torch::equal(of(c.n_classes), params));           // the end token
  EXPECT_THROW(fit->forward(h, params, floor, v), c10::Error);  // the classes are needed
}

}  // namespace
}  // namespace cofs
