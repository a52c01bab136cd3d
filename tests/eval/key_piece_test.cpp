// key_piece_respect (behaviour.h) with the shipped bedroom model on synthetic rooms: it
// tests every room with a bed and another floor object, counts mirror images only where
// they lie on the floor, and, with the plausibility guard on, no drawn object may land
// on the fixed bed (the guard checks every object against those before it, and the
// fixed piece comes first), while the raw sampler's count is whatever the model does.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <filesystem>

#include "eval/behaviour.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "synth/synth.h"

namespace cofs {
namespace {

TEST(KeyPiece, CountsRoomsWithABedAndTheGuardKeepsDrawnObjectsOffIt) {
  LoadedModel lm = load_checkpoint(
      (std::filesystem::path(COFS_SOURCE_DIR) / "models" / "bedroom.pt").string(), torch::kCPU);
  const std::vector<Layout> rooms = synth_rooms(room_type("bedroom"), 77, 10);
  int64_t expected = 0;
  for (const Layout& r : rooms) {
    const bool bed = std::any_of(r.objects.begin(), r.objects.end(),
                                 [](const Object& o) { return is_bed(o.label); });
    const auto floor_objects =
        std::count_if(r.objects.begin(), r.objects.end(),
                      [](const Object& o) { return !is_ceiling_object(o.label); });
    expected += bed && floor_objects >= 2 ? 1 : 0;
  }
  ASSERT_GT(expected, 5);
  SamplingConfig raw;
  raw.refresh = Refresh::kOnce;
  const KeyPieceStats a = key_piece_respect(lm, rooms, raw, torch::kCPU);
  EXPECT_EQ(a.rooms, expected);
  EXPECT_LE(a.mirror_rooms, a.rooms);
  EXPECT_GE(a.rate(), 0.0);
  EXPECT_LE(a.rate(), 1.0);

  SamplingConfig guarded = raw;
  guarded.max_retries = 32;
  const KeyPieceStats g = key_piece_respect(lm, rooms, guarded, torch::kCPU);
  EXPECT_EQ(g.rooms, expected);
  EXPECT_EQ(g.overlapping, 0) << "the guard let a drawn object onto the fixed bed";
}

}  // namespace
}  // namespace cofs
