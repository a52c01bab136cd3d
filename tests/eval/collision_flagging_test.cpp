// collision_flagging (behaviour.h) with the shipped bedroom model on synthetic rooms: the
// rooms it counts are those where both moves are usable (recomputed here), and each
// room's verdict is the sign of the moved object's score at the mirror spot minus its
// score on the largest object (Sampler::object_scores on the same two layouts).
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

TEST(CollisionFlagging, CountsUsableRoomsAndComparesTheTwoMoves) {
  LoadedModel lm = load_checkpoint(
      (std::filesystem::path(COFS_SOURCE_DIR) / "models" / "bedroom.pt").string(), torch::kCPU);
  const std::vector<Layout> rooms = synth_rooms(room_type("bedroom"), 78, 12);
  const double area = 0.05, margin = 0.05;
  int64_t usable = 0, lower_on = 0;
  double gap_sum = 0;
  Sampler sampler(lm, torch::kCPU);
  for (const Layout& r : rooms) {
    std::vector<int> fl;
    for (size_t i = 0; i < r.objects.size(); ++i) {
      if (!is_ceiling_object(r.objects[i].label)) fl.push_back(static_cast<int>(i));
    }
    if (fl.size() < 3) continue;
    auto a = [&](int i) { return footprint_area(r.objects[static_cast<size_t>(i)]); };
    const int big =
        *std::max_element(fl.begin(), fl.end(), [&](int x, int y) { return a(x) < a(y); });
    int small = -1;
    for (int i : fl) {
      if (i != big && (small < 0 || a(i) < a(small))) small = i;
    }
    const Object& piece = r.objects[static_cast<size_t>(big)];
    Layout on = r, mirror = r;
    on.objects[static_cast<size_t>(small)].position.x = piece.position.x;
    on.objects[static_cast<size_t>(small)].position.z = piece.position.z;
    mirror.objects[static_cast<size_t>(small)].position.x = -piece.position.x;
    mirror.objects[static_cast<size_t>(small)].position.z = -piece.position.z;
    const Object& away = mirror.objects[static_cast<size_t>(small)];
    bool ok = overlap_area(on.objects[static_cast<size_t>(small)], piece) > area &&
              outside_distance(away, r.floor) <= margin;
    for (int i : fl)
      ok = ok && (i == small || overlap_area(away, r.objects[static_cast<size_t>(i)]) <= area);
    const CollisionFlagStats one = collision_flagging(lm, {r}, area, margin, torch::kCPU);
    EXPECT_EQ(one.rooms, ok ? 1 : 0);
    if (!ok) continue;
    const double gap = sampler.object_scores(mirror, {small})[0].log_likelihood -
                       sampler.object_scores(on, {small})[0].log_likelihood;
    ++usable;
    lower_on += gap > 0 ? 1 : 0;
    gap_sum += gap;
    EXPECT_EQ(one.lower_on, gap > 0 ? 1 : 0);
    EXPECT_NEAR(one.mean_gap, gap, 1e-9);
  }
  ASSERT_GE(usable, 3) << "too few rooms with both moves";
  const CollisionFlagStats st = collision_flagging(lm, rooms, area, margin, torch::kCPU);
  EXPECT_EQ(st.rooms, usable);
  EXPECT_EQ(st.lower_on, lower_on);
  EXPECT_NEAR(st.mean_gap, gap_sum / static_cast<double>(usable), 1e-9);
}

}  // namespace
}  // namespace cofs
