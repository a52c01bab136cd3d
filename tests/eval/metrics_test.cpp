// Metrics on hand-made inputs: KL on hand-computed histograms, the Frechet distance and
// KID against scipy/numpy (tests/fixtures/eval/reference.json, made by
// make_eval_fixtures.py) and closed forms, collision / out-of-boundary rates on
// constructed layouts, the rule checker summary.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <random>

#include "core/constants.h"
#include "core/error.h"
#include "core/file_io.h"
#include "eval/metrics.h"
#include "layout/room_type.h"
#include "synth/synth.h"

namespace cofs {
namespace {

nlohmann::json reference() {
  return nlohmann::json::parse(read_file(std::string(COFS_FIXTURES) + "/eval/reference.json"));
}

FeatureMatrix matrix(const nlohmann::json& rows) {
  FeatureMatrix m;
  m.rows = static_cast<int64_t>(rows.size());
  m.cols = static_cast<int64_t>(rows.at(0).size());
  for (const auto& r : rows) {
    for (const auto& v : r) m.data.push_back(v.get<float>());
  }
  return m;
}

TEST(CategoryKl, HandComputedHistograms) {
  const double e = 1e-6;
  // gt = (0.5, 0.25, 0.25), gen = (0.25, 0.25, 0.5)
  const double expected =
      0.5 * std::log((0.5 + e) / (0.25 + e)) + 0.25 * std::log((0.25 + e) / (0.5 + e));
  EXPECT_NEAR(category_kl({2, 1, 1}, {1, 1, 2}), expected, 1e-12);
  EXPECT_NEAR(category_kl({2, 1, 1}, {1, 1, 2}), 0.25 * std::log(2.0), 1e-5);
  // Counts are normalised: scaling changes nothing; KL(p || p) = 0.
  EXPECT_NEAR(category_kl({20, 10, 10}, {1, 1, 2}), expected, 1e-12);
  EXPECT_DOUBLE_EQ(category_kl({3, 0, 1}, {6, 0, 2}), 0.0);
  // A class the generator never produces: the eps keeps it finite.
  EXPECT_NEAR(category_kl({1, 0}, {0, 1}), std::log((1 + e) / e), 1e-9);
  // Classes absent from the ground truth contribute nothing.
  EXPECT_NEAR(category_kl({0, 1}, {1, 1}), std::log((1 + e) / (0.5 + e)), 1e-12);
  EXPECT_THROW(category_kl({1, 2}, {1, 2, 3}), InputError);
  EXPECT_THROW(category_kl({1, -2}, {1, 2}), InputError);
  EXPECT_THROW(category_kl({1, NAN}, {1, 2}), InputError);
}

TEST(CategoryKl, ClassHistogramCountsLabels) {
  Layout a, b;
  a.objects.resize(3);
  a.objects[0].label = "bed";
  a.objects[1].label = "lamp";
  a.objects[2].label = "bed";
  b.objects.resize(2);
  b.objects[0].label = "chair";
  b.objects[1].label = "ufo";
  int64_t unknown = -1;
  const auto h = class_histogram({a, b}, {"bed", "chair", "lamp", "sofa"}, &unknown);
  EXPECT_EQ(h, (std::vector<double>{2, 1, 1, 0}));
  EXPECT_EQ(unknown, 1);
  EXPECT_EQ(normalize_histogram(h), (std::vector<double>{0.5, 0.25, 0.25, 0}));
  EXPECT_EQ(normalize_histogram({0, 0}), (std::vector<double>{0, 0}));
}

// The sampling floor: zero when the draw is the ground truth itself, near the
// second-order value (K - 1) / 2 * (1 / N_gt + 1 / N_gen) for rooms of one object drawn
// from the same distribution, and errors on bad input.
TEST(CategoryKl, SamplingFloorIsZeroForTheSameRoomsAndNearTheory) {
  const std::vector<std::vector<double>> same = {{1, 0, 2}, {0, 3, 0}, {2, 1, 1}};
  const std::vector<double> gt = {3, 4, 3};
  for (double v : kl_sampling_floor(gt, same, 3, 5, 7)) EXPECT_NEAR(v, 0.0, 1e-12);

  constexpr int kClasses = 6;
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<int> cls(0, kClasses - 1);
  auto room = [&] {
    std::vector<double> r(kClasses, 0.0);
    r[static_cast<size_t>(cls(rng))] = 1;
    return r;
  };
  std::vector<double> gt_counts(kClasses, 0.0);
  for (int i = 0; i < 400; ++i) {
    const auto r = room();
    for (int c = 0; c < kClasses; ++c)
      gt_counts[static_cast<size_t>(c)] += r[static_cast<size_t>(c)];
  }
  std::vector<std::vector<double>> pool;
  for (int i = 0; i < 8000; ++i) pool.push_back(room());
  const auto floor = kl_sampling_floor(gt_counts, pool, 400, 200, 3);
  ASSERT_EQ(floor.size(), 200u);
  double mean = 0;
  for (double v : floor) mean += v / 200.0;
  // The gt side is one draw, so its share of the expectation scatters: a wide band.
  const double theory = (kClasses - 1) / 2.0 * (1.0 / 400 + 1.0 / 400);
  EXPECT_GT(mean, 0.4 * theory);
  EXPECT_LT(mean, 1.8 * theory);
  // Draws differ; a pool smaller than the draw is sampled with replacement.
  EXPECT_NE(floor[0], floor[1]);
  EXPECT_EQ(kl_sampling_floor(gt, same, 10, 2, 1).size(), 2u);

  EXPECT_THROW(kl_sampling_floor(gt, {}, 3, 1, 1), InputError);
  EXPECT_THROW(kl_sampling_floor(gt, same, 0, 1, 1), InputError);
  EXPECT_THROW(kl_sampling_floor(gt, {{1, 2}}, 3, 1, 1), InputError);
}

TEST(Frechet, MatchesScipyOnFixedFeatures) {
  const auto ref = reference();
  const FeatureMatrix a = matrix(ref["fid"]["a"]), b = matrix(ref["fid"]["b"]);
  const double expected = ref["fid"]["value"].get<double>();
  EXPECT_NEAR(fid_from_features(a, b), expected, 1e-5 * std::max(1.0, expected));
  EXPECT_NEAR(fid_from_features(b, a), expected, 1e-5 * std::max(1.0, expected));
  EXPECT_NEAR(fid_from_features(a, a), 0.0, 1e-6);
}

TEST(Frechet, ClosedForms) {
  // Same covariance, shifted means: |d mu|^2.
  EXPECT_NEAR(frechet_distance({0, 0}, {2, 0.5, 0.5, 1}, {3, 4}, {2, 0.5, 0.5, 1}), 25.0, 1e-9);
  // Diagonal covariances: sum (sqrt(s1) - sqrt(s2))^2.
  EXPECT_NEAR(frechet_distance({0, 0}, {4, 0, 0, 9}, {0, 0}, {1, 0, 0, 1}), 1.0 + 4.0, 1e-9);
  // A singular (rank-deficient) covariance is fine.
  EXPECT_NEAR(frechet_distance({0, 0}, {1, 0, 0, 0}, {0, 0}, {1, 0, 0, 0}), 0.0, 1e-9);
  EXPECT_THROW(frechet_distance({0}, {1}, {0, 0}, {1, 0, 0, 1}), InputError);
  EXPECT_THROW(frechet_distance({NAN}, {1}, {0}, {1}), InputError);
  FeatureMatrix one;
  one.rows = 1;
  one.cols = 2;
  one.data = {1, 2};
  EXPECT_THROW(fid_from_features(one, one), InputError);
}

TEST(Kid, TinyHandComputedCase) {
  // d = 1, k(x, y) = (x y + 1)^3; first set {0, 1}, second {0, 2}, m = 2:
  // off-diagonal kernel sums 2 + 2, divided by m - 1: 4; cross sum 1 + 1 + 1 + 27 = 30,
  // times 2 / m: 30; (4 - 30) / m = -13.
  FeatureMatrix a, b;
  a.rows = b.rows = 2;
  a.cols = b.cols = 1;
  a.data = {0, 1};
  b.data = {0, 2};
  EXPECT_NEAR(kid_from_features(a, b, 1, 1000, 7), -13.0, 1e-9);
  EXPECT_NEAR(kid_from_features(a, b, 5, 1000, 9), -13.0, 1e-9);  // every subset is the full set
  EXPECT_THROW(kid_from_features(a, FeatureMatrix{}, 1, 10), InputError);
}

TEST(Kid, MatchesNumpyWithFullSubsets) {
  const auto ref = reference();
  const FeatureMatrix a = matrix(ref["fid"]["a"]), b = matrix(ref["fid"]["b"]);
  EXPECT_NEAR(kid_from_features(a, b, 3, 1000, 1), ref["kid"]["value"].get<double>(), 1e-6);
  // Subsets smaller than the sets: deterministic per seed.
  EXPECT_DOUBLE_EQ(kid_from_features(a, b, 4, 10, 5), kid_from_features(a, b, 4, 10, 5));
}

TEST(Kid, ResampledScoresHaveOneValuePerRepeat) {
  const auto ref = reference();
  const FeatureMatrix a = matrix(ref["fid"]["a"]), b = matrix(ref["fid"]["b"]);
  const ResampledScores s = resampled_fid_kid(a, b, 4, 3, 5, 20);
  ASSERT_EQ(s.fid.size(), 4u);
  ASSERT_EQ(s.kid.size(), 4u);
  for (double f : s.fid) EXPECT_GT(f, 0.0);
  const MeanStd m = mean_std(s.fid);
  EXPECT_EQ(m.n, 4);
  EXPECT_GT(m.std, 0.0);  // resampling with replacement changes the value
  const MeanStd h = mean_std({1, 3});
  EXPECT_DOUBLE_EQ(h.mean, 2.0);
  EXPECT_DOUBLE_EQ(h.std, 1.0);  // population std, as np.std
}

Object box(const std::string& label, float x, float y, float z, float hx, float hy, float hz) {
  Object o;
  o.label = label;
  o.position = {x, y, z};
  o.half_size = {hx, hy, hz};
  return o;
}

TEST(Physical, TiltedObjectsAreTheFloorObjectsSlightlyOffTheWalls) {
  Layout l;
  l.room_type = "bedroom";
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  constexpr double kDeg = deg_to_rad(1.0);
  auto turned = [](Object o, double yaw) {
    o.yaw = static_cast<float>(yaw);
    return o;
  };
  const Object bed = box("double_bed", 0, 0.3f, 0, 0.8f, 0.3f, 1.0f);
  l.objects = {turned(bed, 0.0),                                                // on the walls
               turned(bed, 1.5 * kDeg),                                         // askew: counts
               turned(bed, 90.0 * kDeg - 8.0 * kDeg),                           // askew: counts
               turned(bed, 0.2 * kDeg),                                         // below 0.5 degrees
               turned(bed, 30.0 * kDeg),                                        // meant
               turned(box("chair", 1, 0.4f, 1, 0.2f, 0.4f, 0.2f), 3.0 * kDeg),  // a seat: meant
               turned(box("pendant_lamp", 0, 2.5f, 0, 0.3f, 0.2f, 0.3f), 2.0 * kDeg)};  // ceiling
  const PhysicalStats s = physical_stats({l});
  EXPECT_EQ(s.floor_objects, 6);
  EXPECT_EQ(s.tilted_objects, 2);
  EXPECT_DOUBLE_EQ(s.tilted_rate(), 2.0 / 6.0);
}

TEST(Physical, CollisionAndOutOfBoundaryRatesOnConstructedLayouts) {
  const FloorPlan floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  Layout l1;
  l1.room_type = "bedroom";
  l1.floor = floor;
  l1.objects = {
      box("double_bed", -1, 0.3f, -1, 0.5f, 0.3f, 0.5f),     // [-1.5, -0.5]^2
      box("nightstand", -0.2f, 0.3f, -1, 0.5f, 0.3f, 0.5f),  // overlaps the bed by 0.2 m^2
      box("pendant_lamp", -1, 2.5f, -1, 0.3f, 0.2f, 0.3f),   // above the bed: ignored
      box("wardrobe", 2.0f, 1, 1, 0.2f, 1, 0.3f),            // 0.2 m outside
      box("chair", 1.0f, 0.4f, -1.8f, 0.2f, 0.4f, 0.25f),    // 0.05 m outside: within the margin
      box("stool", 0.5f, 0.2f, 1.0f, 0.2f, 0.2f, 0.2f),      // overlaps the table by 0.02 m^2 only
      box("table", 0.85f, 0.4f, 1.0f, 0.2f, 0.4f, 0.2f),
  };
  Layout l2;
  l2.room_type = "bedroom";
  l2.floor = floor;
  l2.objects = {
      box("double_bed", 0, 0.3f, 0, 0.8f, 0.3f, 1.0f),
      box("ceiling_lamp", 2.5f, 2.6f, 0, 0.2f, 0.1f, 0.2f)};  // a lamp outside the room counts
  const PhysicalStats s = physical_stats({l1, l2});
  EXPECT_EQ(s.scenes, 2);
  EXPECT_EQ(s.objects, 9);
  EXPECT_EQ(s.floor_objects, 7);
  EXPECT_EQ(s.colliding_pairs, 1);
  EXPECT_EQ(s.colliding_objects, 2);
  EXPECT_EQ(s.colliding_scenes, 1);
  EXPECT_EQ(s.outside_objects, 2);
  EXPECT_EQ(s.outside_scenes, 2);
  EXPECT_DOUBLE_EQ(s.collision_scene_rate(), 0.5);
  EXPECT_DOUBLE_EQ(s.collision_object_rate(), 2.0 / 7.0);
  EXPECT_DOUBLE_EQ(s.outside_scene_rate(), 1.0);
  EXPECT_DOUBLE_EQ(s.outside_object_rate(), 2.0 / 9.0);
  // The same counts by class, and the colliding pair by its two labels.
  ASSERT_EQ(s.by_class.size(), 8u);
  EXPECT_EQ(s.by_class.at("double_bed").objects, 2);
  EXPECT_EQ(s.by_class.at("double_bed").colliding, 1);
  EXPECT_EQ(s.by_class.at("nightstand").colliding, 1);
  EXPECT_EQ(s.by_class.at("stool").colliding, 0);
  EXPECT_EQ(s.by_class.at("wardrobe").outside, 1);
  EXPECT_EQ(s.by_class.at("ceiling_lamp").outside, 1);
  EXPECT_EQ(s.by_class.at("chair").outside, 0);
  ASSERT_EQ(s.colliding_pairs_by_classes.size(), 1u);
  EXPECT_EQ(s.colliding_pairs_by_classes.at("double_bed / nightstand"), 1);
  // ... and by the later object's class: the nightstand came second.
  ASSERT_EQ(s.colliding_pairs_by_later_class.size(), 1u);
  EXPECT_EQ(s.colliding_pairs_by_later_class.at("nightstand"), 1);
  int64_t objects = 0, colliding = 0, outside = 0;
  for (const auto& [label, c] : s.by_class) {
    objects += c.objects;
    colliding += c.colliding;
    outside += c.outside;
  }
  EXPECT_EQ(objects, s.objects);
  EXPECT_EQ(colliding, s.colliding_objects);
  EXPECT_EQ(outside, s.outside_objects);

  // Thresholds are options: a stricter collision area catches the stool and table, a
  // tighter margin the chair.
  PhysicalOptions strict;
  strict.collision_area = 0.01;
  strict.outside_margin = 0.01;
  const PhysicalStats t = physical_stats({l1, l2}, strict);
  EXPECT_EQ(t.colliding_pairs, 2);
  EXPECT_EQ(t.colliding_objects, 4);
  EXPECT_EQ(t.outside_objects, 3);
  EXPECT_DOUBLE_EQ(physical_stats({}).collision_scene_rate(), 0.0);
}

TEST(Physical, OrientationOfWallObjects) {
  const FloorPlan floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  Layout l;
  l.floor = floor;
  l.objects = {
      box("wardrobe", 0, 1, -1.7f, 1, 1, 0.3f),         // back to z = -2, front +z (yaw 0)
      box("wardrobe", 0, 1, 1.7f, 1, 1, 0.3f),          // the same yaw at z = +2: facing the wall
      box("nightstand", 1, 0.3f, 1, 0.2f, 0.3f, 0.2f),  // not a wall object
  };
  l.objects[1].yaw = 0.0f;
  const PhysicalStats s = physical_stats({l});
  EXPECT_EQ(s.wall_objects, 2);
  EXPECT_EQ(s.wall_objects_facing, 1);
  EXPECT_DOUBLE_EQ(s.orientation_rate(), 0.5);
  EXPECT_EQ(s.by_class.at("wardrobe").wall, 2);
  EXPECT_EQ(s.by_class.at("wardrobe").facing, 1);
  EXPECT_EQ(s.by_class.at("nightstand").wall, 0);
  EXPECT_NEAR(implausibility(s), (0.0 + 0.0 + 0.5) / 3.0, 1e-12);
  // The synthetic generator's rooms: every wall object faces away from its nearest wall.
  const PhysicalStats gt = physical_stats(synth_rooms(room_type("bedroom"), 5, 50));
  EXPECT_GT(gt.wall_objects, 50);
  EXPECT_GE(gt.orientation_rate(), 0.97);
  EXPECT_EQ(gt.wall_objects_back_at_wall, 0);
}

// A wall object turned the right way but a few centimetres off its wall in a corner fails
// the orientation test (a side is nearer than the back) and counts as back at the wall; one
// turned with its front to the wall does not.
TEST(Physical, BackAtWallSeparatesACornerFromAWrongYaw) {
  Layout l;
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  l.objects = {
      // Back (+z, yaw pi) 0.08 m from z = 2, left side flush with x = -2.
      box("wardrobe", -1.0f, 1, 1.62f, 1, 1, 0.3f),
      // Front (yaw 0, +z) against z = 2, back 3.4 m from z = -2.
      box("wardrobe", 1.0f, 1, -0.3f, 0.5f, 1, 0.3f),
  };
  l.objects[0].yaw = 3.14159265f;
  l.objects[1].position.z = 1.7f;
  const PhysicalStats s = physical_stats({l});
  EXPECT_EQ(s.wall_objects, 2);
  EXPECT_EQ(s.wall_objects_facing, 0);
  EXPECT_EQ(s.wall_objects_back_at_wall, 1);
  EXPECT_EQ(s.by_class.at("wardrobe").back_at_wall, 1);
  EXPECT_DOUBLE_EQ(s.orientation_rate(), 0.0);
  EXPECT_DOUBLE_EQ(s.back_at_wall_rate(), 0.5);
  // Flush with its wall as well, the first faces its nearest wall (within the tolerance).
  l.objects[0].position.z = 1.7f;
  const PhysicalStats t = physical_stats({l});
  EXPECT_EQ(t.wall_objects_facing, 1);
  EXPECT_EQ(t.wall_objects_back_at_wall, 0);
  EXPECT_DOUBLE_EQ(t.back_at_wall_rate(), 0.5);
}

TEST(Rules, SynthRoomsPassAndBrokenRoomsDoNot) {
  const auto rooms = synth_rooms(room_type("bedroom"), 3, 4);
  const RuleStats s = rule_stats(rooms);
  EXPECT_EQ(s.layouts, 4);
  EXPECT_DOUBLE_EQ(s.pass_rate, 1.0);
  EXPECT_DOUBLE_EQ(s.mean_score, 1.0);
  Layout broken = rooms[0];
  for (auto& o : broken.objects) o.position.x += 20;  // everything outside the floor
  const RuleStats b = rule_stats({rooms[1], broken});
  EXPECT_DOUBLE_EQ(b.pass_rate, 0.5);
  EXPECT_LT(b.mean_score, 1.0);
  bool outside = false;
  for (const auto& [rule, n] : b.violations_by_rule) outside |= rule == "outside_floor" && n == 1;
  EXPECT_TRUE(outside);
}

}  // namespace
}  // namespace cofs
