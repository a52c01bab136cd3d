// Behaviour of the shipped bedroom model (issue 8), on 40 held-out synthetic bedrooms
// (seed 12345; it was trained on seed 1): it copies a layout shown in full in the
// condition, and the yaw it gives a wall object changes when the object moves to the
// other side of the room. The collapsed models before session 2 scored yaw copy 0.455
// and dependence 0.012; models/bedroom.pt of session 2 (step 5250) 1.000 and 0.867 on the
// test split. The first object's position distribution changes with the floor plan:
// total variation 0.479 over 24 rooms for that model.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "eval/behaviour.h"
#include "layout/geometry.h"
#include "layout/plausibility.h"
#include "layout/room_type.h"
#include "sample/sampler.h"
#include "sample_test_util.h"
#include "synth/rules.h"
#include "synth/synth.h"

namespace cofs {
namespace {

// One request per synthetic room of `room` (its floor plan and object count, no condition).
std::vector<SampleRequest> synth_requests(const char* room, uint64_t seed, size_t n) {
  std::vector<SampleRequest> reqs;
  for (const Layout& l : synth_rooms(room_type(room), seed, n)) {
    SampleRequest r;
    r.floor = l.floor;
    r.n_objects = static_cast<int>(l.objects.size());
    reqs.push_back(r);
  }
  return reqs;
}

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
    cfg.drop_unresolved = false;  // every room keeps its one object: the rule under test
    cfg.key_piece_first = false;  // which would make every one-object room's object a bed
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

// The guard's last resort (SamplingConfig::drop_unresolved): on cramped floors an object
// that still does not fit after the retries is left out, so that every object of the
// output passes the guard's rules, except the room's bed, which instead has the objects
// it collides with left out, and a room's first object, kept so that no room is empty;
// an object whose class and position the condition fixed stays, wherever it is;
// --keep-unresolved keeps them all.
TEST(ShippedBehaviour, GuardLeavesOutWhatDoesNotFitButNeverAFixedObject) {
  const std::filesystem::path path = test::shipped_bedroom_model();
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  Sampler sampler(m, torch::kCPU);
  SampleRequest cramped;
  cramped.floor =
      FloorPlan::from_points({{-1.0f, 1.3f}, {-1.0f, -1.3f}, {1.0f, -1.3f}, {1.0f, 1.3f}});
  cramped.n_objects = 7;
  std::vector<SampleRequest> reqs(12, cramped);
  // One request fixes a wardrobe's class and place half out of the floor.
  ObjectCondition wardrobe;
  wardrobe.label = "wardrobe";
  wardrobe.values[kTx] = 1.0f;
  wardrobe.values[kTz] = 0.0f;
  reqs[0].condition.objects.push_back(wardrobe);
  SamplingConfig cfg;
  cfg.seed = 3;
  cfg.max_retries = 4;
  SampleStats dropping, keeping;
  const auto dropped = sampler.sample(reqs, cfg, &dropping);
  cfg.drop_unresolved = false;
  const auto kept = sampler.sample(reqs, cfg, &keeping);
  std::printf(
      "7 objects on 2 x 2.6 m, 4 retries: %lld left out, %lld kept implausible; "
      "keeping: %lld implausible\n",
      static_cast<long long>(dropping.dropped), static_cast<long long>(dropping.unresolved),
      static_cast<long long>(keeping.unresolved));
  EXPECT_GT(dropping.dropped, 0) << "nothing was left out: the test floor is not cramped enough";
  EXPECT_EQ(keeping.dropped, 0);
  int64_t objects = 0;
  for (const Layout& l : kept) EXPECT_EQ(l.objects.size(), 7u);
  for (size_t i = 0; i < dropped.size(); ++i) {
    const Layout& l = dropped[i];
    objects += static_cast<int64_t>(l.objects.size());
    if (i == 0) {
      ASSERT_FALSE(l.objects.empty());
      EXPECT_EQ(l.objects[0].label, "wardrobe") << "the fixed wardrobe was left out";
      EXPECT_NEAR(l.objects[0].position.x, 1.0f, 1e-4);
    }
    bool bed_seen = false;
    for (size_t j = 0; j < l.objects.size(); ++j) {
      const Object& o = l.objects[j];
      const bool lone_key = is_key_piece("bedroom", o.label) && !bed_seen;
      bed_seen |= is_key_piece("bedroom", o.label);
      if (i == 0 && j == 0) continue;  // fixed: stays wherever it is
      const std::string w =
          "room " + std::to_string(i) + ", object " + std::to_string(j) + " (" + o.label + ")";
      // The room's bed may stay out of the floor or turned, but what it collided with
      // made room for it (the fixed wardrobe excepted); so may a room's first object (a
      // room is never left empty).
      if (!lone_key && j > 0) {
        EXPECT_LE(outside_distance(o, l.floor), cfg.outside_margin) << w << ": out of the floor";
        if (is_wall_standing(o.label)) {
          EXPECT_TRUE(back_faces_nearest_wall(o, l.floor)) << w << ": back not to its wall";
        }
      }
      if (is_ceiling_object(o.label)) continue;
      for (size_t q = 0; q < j; ++q) {
        if (is_ceiling_object(l.objects[q].label) || (i == 0 && q == 0)) continue;
        EXPECT_LE(overlap_area(o, l.objects[q]), cfg.collision_area)
            << w << " collides with object " << q << " (" << l.objects[q].label << ")";
      }
    }
  }
  EXPECT_EQ(objects, dropping.objects);
  EXPECT_EQ(objects + dropping.dropped, 12 * 7);
}

// The guard's height tests (SamplingConfig::guard_heights) where a shipped model floats
// objects or hangs lamps too low without them: session 20's dining model did so in 10-13 of
// 100 of its own rooms; session 30's models do not in these 32, so the library model on
// dining floor plans (a request out of its room type, 14 violations) stands in. The rules
// checker's floating (for classes that do not hang on walls) and lamp_height violations go
// to what the retries could not resolve.
TEST(ShippedBehaviour, HeightsGuardStandsFurnitureOnTheFloorAndHangsLampsHigh) {
  const std::filesystem::path path = test::shipped_model("library");
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  Sampler sampler(m, torch::kCPU);
  const std::vector<SampleRequest> reqs = synth_requests("diningroom", 777, 32);
  auto height_rule = [](const Layout& l, const RuleViolation& v) {
    return v.rule == "lamp_height" ||
           (v.rule == "floating" && !may_hang_on_wall(l.objects.at(v.objects.at(0)).label));
  };
  SamplingConfig cfg;
  cfg.seed = 3;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 16;
  const auto [off, on, st_off, st_on] =
      test::guard_switch(sampler, reqs, cfg, &SamplingConfig::guard_heights, height_rule);
  std::printf(
      "floating / lamp height violations: %d without the heights (%lld resampled), %d "
      "with them (%lld resampled, %lld unresolved)\n",
      off, static_cast<long long>(st_off.retries), on, static_cast<long long>(st_on.retries),
      static_cast<long long>(st_on.unresolved));
  EXPECT_GT(off, 0);  // the case the option is for
  EXPECT_LE(on, st_on.unresolved);
  EXPECT_LT(on, off);
}

// SamplingConfig::key_piece_first with the shipped living room model: drawing the first
// object among the sofas makes a room with s sofas s times as likely (random-order
// training: any of its objects comes first alike), and guarded living rooms had 29% more
// sofas than the ground truth (docs/quality.md, session 20). The sampler keeps such a room
// with chance 1 / s and draws it again otherwise, so the share of rooms with several
// sofas stays the model's own (the guard without key_piece_first), not about twice it.
TEST(ShippedBehaviour, KeyPieceFirstKeepsTheModelsShareOfRoomsWithSeveralSofas) {
  const std::filesystem::path path = test::shipped_model("livingroom");
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  Sampler sampler(m, torch::kCPU);
  const std::vector<SampleRequest> reqs = synth_requests("livingroom", 778, 96);
  auto count = [](const std::vector<Layout>& layouts, int* with_sofa, int* several) {
    *with_sofa = *several = 0;
    for (const Layout& l : layouts) {
      const auto n = std::count_if(l.objects.begin(), l.objects.end(),
                                   [](const Object& o) { return is_sofa(o.label); });
      *with_sofa += n > 0;
      *several += n > 1;
    }
  };
  SamplingConfig cfg;
  cfg.seed = 5;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 2;
  cfg.key_piece_first = false;
  int off_sofa = 0, off_several = 0, on_sofa = 0, on_several = 0;
  count(sampler.sample(reqs, cfg), &off_sofa, &off_several);
  cfg.key_piece_first = true;
  SampleStats st;
  count(sampler.sample(reqs, cfg, &st), &on_sofa, &on_several);
  std::printf(
      "rooms with a sofa / with several: %d / %d without key_piece_first, %d / %d with it "
      "(%lld rooms drawn again)\n",
      off_sofa, off_several, on_sofa, on_several, static_cast<long long>(st.redrawn));
  EXPECT_EQ(on_sofa, 96);
  EXPECT_GT(off_several, 0);  // the case the redraw is for
  EXPECT_GT(st.redrawn, 0);
  // Without the redraw: about 2 x off_several / (1 + off_several / off_sofa) rooms.
  EXPECT_LE(on_several, off_several * 3 / 2 + 2);
}

// Counts the rules checker's chair_at_table violations (test::count_violations).
bool chair_at_no_table(const Layout&, const RuleViolation& v) {
  return v.rule == "chair_at_table";
}

// The chair-at-table test (SamplingConfig::guard_chairs) with the shipped dining model,
// whose checkpoint records it on: 161 of 200 guarded test rooms had a dining chair at no
// table without it (session 21). Unset, the sampler takes the checkpoint's choice; with
// it no room keeps such a chair, without it some do.
TEST(ShippedBehaviour, DiningModelRecordsTheChairTestAndItLeavesNoChairWithoutATable) {
  const std::filesystem::path path = test::shipped_model("diningroom");
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  EXPECT_TRUE(m.meta.guard_chairs);
  Sampler sampler(m, torch::kCPU);
  const std::vector<SampleRequest> reqs = synth_requests("diningroom", 779, 32);
  SamplingConfig cfg;
  cfg.seed = 4;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 8;
  ASSERT_FALSE(cfg.guard_chairs.has_value());
  EXPECT_TRUE(sampler.resolved(cfg).guard_chairs.value_or(false));
  SampleStats st_model, st_off;
  const int by_model =
      test::count_violations(sampler.sample(reqs, cfg, &st_model), chair_at_no_table);
  cfg.guard_chairs = false;
  EXPECT_FALSE(*sampler.resolved(cfg).guard_chairs);
  const int off = test::count_violations(sampler.sample(reqs, cfg, &st_off), chair_at_no_table);
  std::printf(
      "dining chairs at no table: %d with the test off (%lld left out), %d as the model "
      "records it (%lld left out)\n",
      off, static_cast<long long>(st_off.dropped), by_model,
      static_cast<long long>(st_model.dropped));
  EXPECT_GT(off, 0);  // the case the test is for
  EXPECT_EQ(by_model, 0);
}

// The chair test with the shipped living model, which places few chairs at a table (38%
// of chairs redrawn with the rest of the room fixed land at one, session 28's model; 18%
// for session 16's): the chairs drawn before their table are drawn again after the whole
// layout, a set of chairs without a table gets one (the first chair's slot), and those that
// still stand at no table leave, so no room keeps a chair at no table. Some chairs are
// reseated (35 of 103 here with session 28's model, 34 objects left out; 23 and 52 before
// the set got its table; 7 of 112 with session 16's model).
TEST(ShippedBehaviour, ChairTestReseatsTheLivingModelsChairsRatherThanLeavingThemOut) {
  const std::filesystem::path path = test::shipped_model("livingroom");
  ASSERT_TRUE(std::filesystem::exists(path)) << "the shipped model is missing: " << path;
  LoadedModel m = load_checkpoint(path, torch::kCPU);
  EXPECT_FALSE(m.meta.guard_chairs);
  Sampler sampler(m, torch::kCPU);
  const std::vector<SampleRequest> reqs = synth_requests("livingroom", 779, 32);
  auto chairs = [](const std::vector<Layout>& ls) {
    int n = 0;
    for (const Layout& l : ls) {
      n += static_cast<int>(std::count_if(l.objects.begin(), l.objects.end(),
                                          [](const Object& o) { return is_table_chair(o.label); }));
    }
    return n;
  };
  SamplingConfig cfg;
  cfg.seed = 4;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 8;
  SampleStats st_off, st_on;
  const std::vector<Layout> off = sampler.sample(reqs, cfg, &st_off);
  cfg.guard_chairs = true;
  const std::vector<Layout> on = sampler.sample(reqs, cfg, &st_on);
  const int bad_off = test::count_violations(off, chair_at_no_table);
  const int bad_on = test::count_violations(on, chair_at_no_table);
  std::printf(
      "living: chairs at no table %d -> %d; table chairs %d -> %d; left out %lld -> %lld; "
      "tables drawn for chairs without one %lld\n",
      bad_off, bad_on, chairs(off), chairs(on), static_cast<long long>(st_off.dropped),
      static_cast<long long>(st_on.dropped), static_cast<long long>(st_on.tables_added));
  EXPECT_GT(bad_off, 0);  // the case the test is for
  EXPECT_EQ(bad_on, 0);
  EXPECT_GT(chairs(on), 0) << "no chair was reseated at a table";
  EXPECT_EQ(st_off.tables_added, 0);
  // Reseated rather than left out (the test's name): session 37's file reseated 45 and left
  // out 21 (3 tables drawn for chair sets), session 38's (the grid at 64 x 64 cells) 71 and 14
  // (no table drawn on these 32 rooms; the table-for-a-set path:
  // SamplerTest.ChairTestDrawsATableForChairsThatHaveNone).
  EXPECT_LT(st_on.dropped, chairs(on)) << "the chair test left out more chairs than it seated";
}

}  // namespace
}  // namespace cofs
