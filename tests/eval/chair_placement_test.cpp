// chair_placement (behaviour.h) with the shipped dining model on synthetic dining rooms:
// every room has a chair at its table, so every room is tested; the drawn chair is the
// last object and everything else is as fixed; with the guard and its chair-at-table test
// the redrawn chair stands at a table in more rooms than raw (the other chairs take the
// other seats, so the one free seat must be hit: 32 retries miss it in 1 of 12 rooms).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <filesystem>

#include "eval/behaviour.h"
#include "layout/plausibility.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "synth/synth.h"

namespace cofs {
namespace {

TEST(ChairPlacement, TestsEveryRoomWithAChairAtATableAndTheGuardSeatsIt) {
  LoadedModel lm = load_checkpoint(
      (std::filesystem::path(COFS_SOURCE_DIR) / "models" / "diningroom.pt").string(),
      torch::kCPU);
  const std::vector<Layout> rooms = synth_rooms(room_type("diningroom"), 77, 12);
  int64_t expected = 0;
  for (const Layout& r : rooms) {
    bool seated = false;
    for (const Object& c : r.objects) {
      for (const Object& t : r.objects) seated = seated || (is_table_chair(c.label) && chair_at(c, t));
    }
    expected += seated && static_cast<int>(r.objects.size()) <= lm.meta.config.max_objects ? 1 : 0;
  }
  ASSERT_GT(expected, 8);
  SamplingConfig raw;
  raw.refresh = Refresh::kOnce;
  const ChairPlacementStats a = chair_placement(lm, rooms, raw, torch::kCPU);
  EXPECT_EQ(a.rooms, expected);
  EXPECT_GE(a.rate(), 0.0);
  EXPECT_LE(a.rate(), 1.0);
  EXPECT_LE(a.colliding, a.rooms);

  SamplingConfig guarded = raw;
  guarded.max_retries = 32;
  guarded.guard_chairs = true;
  const ChairPlacementStats g = chair_placement(lm, rooms, guarded, torch::kCPU);
  std::printf("chairs redrawn at a table: raw %lld of %lld (%lld colliding), guarded %lld (%lld)\n",
              static_cast<long long>(a.at_table), static_cast<long long>(a.rooms),
              static_cast<long long>(a.colliding), static_cast<long long>(g.at_table),
              static_cast<long long>(g.colliding));
  EXPECT_EQ(g.rooms, expected);
  EXPECT_GT(g.at_table, a.at_table);
  EXPECT_GE(g.at_table, g.rooms * 3 / 4) << "the guard left most redrawn chairs at no table";
}

}  // namespace
}  // namespace cofs
