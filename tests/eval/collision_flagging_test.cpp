// collision_flagging (behaviour.h) with the shipped bedroom model on synthetic rooms: it
// counts the rooms with 3 or more floor objects, the control only where the mirror spot
// is on the floor and free, and "flagged" is exactly "the moved object has the lowest
// object score" (checked room by room against Sampler::object_scores on the same move).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <filesystem>

#include "eval/behaviour.h"
#include "layout/geometry.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "synth/synth.h"

namespace cofs {
namespace {

TEST(CollisionFlagging, CountsTheRoomsAndFlagsExactlyTheLowestScoredMove) {
  LoadedModel lm = load_checkpoint(
      (std::filesystem::path(COFS_SOURCE_DIR) / "models" / "bedroom.pt").string(), torch::kCPU);
  const std::vector<Layout> rooms = synth_rooms(room_type("bedroom"), 78, 8);
  const double area = 0.05, margin = 0.05;
  int64_t expected = 0, flagged = 0;
  Sampler sampler(lm, torch::kCPU);
  for (const Layout& r : rooms) {
    std::vector<int> fl;
    for (size_t i = 0; i < r.objects.size(); ++i) {
      if (!is_ceiling_object(r.objects[i].label)) fl.push_back(static_cast<int>(i));
    }
    if (fl.size() < 3) continue;
    auto a = [&](int i) { return footprint_area(r.objects[static_cast<size_t>(i)]); };
    const int big = *std::max_element(fl.begin(), fl.end(), [&](int x, int y) { return a(x) < a(y); });
    int small = -1;
    for (int i : fl) {
      if (i != big && (small < 0 || a(i) < a(small))) small = i;
    }
    Layout on = r;
    on.objects[static_cast<size_t>(small)].position.x = r.objects[static_cast<size_t>(big)].position.x;
    on.objects[static_cast<size_t>(small)].position.z = r.objects[static_cast<size_t>(big)].position.z;
    ASSERT_GT(overlap_area(on.objects[static_cast<size_t>(small)], on.objects[static_cast<size_t>(big)]),
              area);
    ++expected;
    const auto scores = sampler.object_scores(on);
    double own = 0, lowest_other = 1e300;
    for (const auto& s : scores) {
      if (s.index == small) own = s.log_likelihood;
      else lowest_other = std::min(lowest_other, s.log_likelihood);
    }
    flagged += own <= lowest_other ? 1 : 0;
    // Room by room, the metric agrees.
    const CollisionFlagStats one = collision_flagging(lm, {r}, area, margin, torch::kCPU);
    EXPECT_EQ(one.rooms, 1);
    EXPECT_EQ(one.flagged, own <= lowest_other ? 1 : 0);
    EXPECT_LE(one.mirror_rooms, 1);
  }
  ASSERT_GE(expected, 4);
  const CollisionFlagStats st = collision_flagging(lm, rooms, area, margin, torch::kCPU);
  EXPECT_EQ(st.rooms, expected);
  EXPECT_EQ(st.flagged, flagged);
  EXPECT_LE(st.mirror_rooms, st.rooms);
  EXPECT_LE(st.flagged_mirror, st.mirror_rooms);
}

}  // namespace
}  // namespace cofs
