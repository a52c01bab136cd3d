// relation_placement (behaviour.h) with the shipped models on synthetic rooms: every room
// with an object that meets the relation is tested; the redrawn object is the last and
// everything else is as fixed. Chairs in dining rooms: with the guard and its
// chair-at-table test the redrawn chair stands at a table in more rooms than raw (the
// other chairs take the other seats, so the one free seat must be hit: 32 retries miss it
// in 1 of 12 rooms). Nightstands and TV stands in bedrooms: counted where the room has
// them, and the guard (its relation tests) seats them by a bed / in a seat's view.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "eval/behaviour.h"
#include "layout/plausibility.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "synth/synth.h"

namespace cofs {
namespace {

LoadedModel shipped(const char* room) {
  return load_checkpoint(
      (std::filesystem::path(COFS_SOURCE_DIR) / "models" / (std::string(room) + ".pt")).string(),
      torch::kCPU);
}

// Rooms with an object of class test `is` that meets `meets` with another object.
template <class Is, class Meets>
int64_t rooms_with(const std::vector<Layout>& rooms, int max_objects, Is is, Meets meets) {
  int64_t n = 0;
  for (const Layout& r : rooms) {
    bool any = false;
    for (const Object& o : r.objects) {
      for (const Object& p : r.objects) any = any || (&o != &p && is(o) && meets(o, p));
    }
    n += any && static_cast<int>(r.objects.size()) <= max_objects ? 1 : 0;
  }
  return n;
}

TEST(RelationPlacement, ChairsInDiningRoomsAndTheGuardSeatsThem) {
  LoadedModel lm = shipped("diningroom");
  const std::vector<Layout> rooms = synth_rooms(room_type("diningroom"), 77, 12);
  const int64_t expected = rooms_with(
      rooms, lm.meta.config.max_objects, [](const Object& o) { return is_table_chair(o.label); },
      [](const Object& c, const Object& t) { return chair_at(c, t); });
  ASSERT_GT(expected, 8);
  SamplingConfig raw;
  raw.refresh = Refresh::kOnce;
  const PlacementStats a =
      relation_placement(lm, rooms, Placement::kChairAtTable, raw, torch::kCPU);
  EXPECT_EQ(a.rooms, expected);
  EXPECT_GE(a.rate(), 0.0);
  EXPECT_LE(a.rate(), 1.0);
  EXPECT_LE(a.colliding, a.rooms);

  SamplingConfig guarded = raw;
  guarded.max_retries = 32;
  guarded.guard_chairs = true;
  const PlacementStats g =
      relation_placement(lm, rooms, Placement::kChairAtTable, guarded, torch::kCPU);
  std::printf("chairs redrawn at a table: raw %lld of %lld (%lld colliding), guarded %lld (%lld)\n",
              static_cast<long long>(a.met), static_cast<long long>(a.rooms),
              static_cast<long long>(a.colliding), static_cast<long long>(g.met),
              static_cast<long long>(g.colliding));
  EXPECT_EQ(g.rooms, expected);
  EXPECT_GT(g.met, a.met);
  EXPECT_GE(g.met, g.rooms * 3 / 4) << "the guard left most redrawn chairs at no table";
}

TEST(RelationPlacement, NightstandsAndTvStandsInBedrooms) {
  LoadedModel lm = shipped("bedroom");
  const std::vector<Layout> rooms = synth_rooms(room_type("bedroom"), 78, 16);
  const int max_k = lm.meta.config.max_objects;
  const int64_t nightstands = rooms_with(
      rooms, max_k, [](const Object& o) { return o.label == "nightstand"; },
      [](const Object& n, const Object& b) { return is_bed(b.label) && nightstand_beside(n, b); });
  const int64_t tvs = rooms_with(
      rooms, max_k, [](const Object& o) { return o.label == "tv_stand"; },
      [](const Object& tv, const Object& s) {
        return (is_sofa(s.label) || is_bed(s.label)) && seat_faces_tv(s, tv);
      });
  ASSERT_GT(nightstands, 8);
  SamplingConfig raw;
  raw.refresh = Refresh::kOnce;
  SamplingConfig guarded = raw;
  guarded.max_retries = 32;
  for (Placement p : {Placement::kNightstandByBed, Placement::kTvFacedBySeat}) {
    const PlacementStats a = relation_placement(lm, rooms, p, raw, torch::kCPU);
    const PlacementStats g = relation_placement(lm, rooms, p, guarded, torch::kCPU);
    std::printf("%s: raw %lld of %lld, guarded %lld\n", placement_name(p),
                static_cast<long long>(a.met), static_cast<long long>(a.rooms),
                static_cast<long long>(g.met));
    EXPECT_EQ(a.rooms, p == Placement::kNightstandByBed ? nightstands : tvs) << placement_name(p);
    EXPECT_EQ(g.rooms, a.rooms);
    EXPECT_GE(g.met, a.met) << placement_name(p);
    if (g.rooms > 0) {
      EXPECT_GE(g.met, g.rooms * 3 / 4) << placement_name(p);
    }
  }
}

}  // namespace
}  // namespace cofs
