// Behaviour of the shipped bedroom model (issue 8), on 40 held-out synthetic bedrooms
// (seed 12345; it was trained on seed 1): it copies a layout shown in full in the
// condition, and the yaw it gives a wall object changes when the object moves to the
// other side of the room. The collapsed models before session 2 scored yaw copy 0.455
// and dependence 0.012; models/bedroom.pt of session 2 (step 5250) 1.000 and 0.867 on the
// test split. The first object's position distribution changes with the floor plan:
// total variation 0.479 over 24 rooms for that model.
#include <gtest/gtest.h>

#include <filesystem>

#include "eval/behaviour.h"
#include "layout/room_type.h"
#include "sample/sampler.h"
#include "sample_test_util.h"
#include "synth/synth.h"

namespace cofs {
namespace {

TEST(ShippedBehaviour, BedroomModelCopiesLayoutsAndItsYawDependsOnPosition) {
  const std::filesystem::path path = test::shipped_bedroom_model();
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  const auto rooms = synth_rooms(room_type("bedroom"), 12345, 40);
  const CopyStats c = copy_test(m, rooms, 3.0, torch::kCPU);
  int64_t n = 0;
  const double tv = yaw_dependence(m, rooms, torch::kCPU, &n);
  std::printf("copy: class %.3f tx %.3f yaw %.3f; yaw dependence %.3f over %lld rooms\n",
              c.class_rate(), c.value_rate(0), c.value_rate(6), tv, static_cast<long long>(n));
  EXPECT_GE(c.class_rate(), 0.95);
  EXPECT_GE(c.value_rate(6), 0.9);
  EXPECT_GE(c.min_value_rate(), 0.8);
  EXPECT_GE(n, 30);
  EXPECT_GE(tv, 0.5) << "the yaw does not depend on where the object stands";
}

TEST(ShippedBehaviour, BedroomPositionsDependOnTheFloorPlan) {
  const std::filesystem::path path = test::shipped_bedroom_model();
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  auto rooms = synth_rooms(room_type("bedroom"), 12345, 30);
  int64_t n = 0;
  const double tv = floor_dependence(m, rooms, torch::kCPU, &n);
  for (auto& r : rooms) r.floor = rooms[0].floor;  // every pair on the same floor: no change
  const double same = floor_dependence(m, rooms, torch::kCPU);
  std::printf("floor dependence %.3f over %lld rooms (same floor: %.3g)\n", tv,
              static_cast<long long>(n), same);
  EXPECT_GE(n, 20);
  EXPECT_NEAR(same, 0.0, 1e-6);
  EXPECT_GE(tv, 0.25) << "the first object's position ignores the floor plan";
}

// The guard's key-piece rule (sample/sampler.cpp): a bed the model drew first keeps its
// class through the retries, and a bed that a retry drew in place of something else is
// not locked in. On a 1.5 x 2 m floor with one object, where little fits, the guarded
// rooms hold about as many beds as the raw ones: before the second half of the rule,
// the retries turned nightstands into beds and kept them (10 beds raw, 28 guarded, 27
// objects unresolved of 64; now 10, 10 and 10); without the first half, beds would be traded away.
TEST(ShippedBehaviour, GuardKeepsTheBedsTheModelDrewAndLocksInNoOthers) {
  const std::filesystem::path path = test::shipped_bedroom_model();
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  Sampler sampler(m, torch::kCPU);
  SampleRequest r;
  r.floor =
      FloorPlan::from_points({{-0.75f, 1.0f}, {-0.75f, -1.0f}, {0.75f, -1.0f}, {0.75f, 1.0f}});
  r.n_objects = 1;
  const std::vector<SampleRequest> reqs(64, r);
  auto beds = [&](int retries, SampleStats* st) {
    SamplingConfig cfg;
    cfg.seed = 5;
    cfg.max_retries = retries;
    int n = 0;
    for (const Layout& l : sampler.sample(reqs, cfg, st))
      n += is_bed(l.objects.at(0).label) ? 1 : 0;
    return n;
  };
  SampleStats raw_st, guard_st;
  const int raw = beds(0, &raw_st), guarded = beds(32, &guard_st);
  std::printf("beds of 64: raw %d, guarded %d (%lld unresolved)\n", raw, guarded,
              static_cast<long long>(guard_st.unresolved));
  EXPECT_LE(guarded, raw + 6) << "the guard locked in beds that it drew itself";
  EXPECT_GE(guarded, raw - 6) << "the guard traded the model's beds for other classes";
}

}  // namespace
}  // namespace cofs
