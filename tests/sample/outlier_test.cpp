// Outlier detection with the shipped bedroom model (paper, "Outlier Detection"): in 50
// held-out synthetic bedrooms (seed 12345; the model was trained on seed 1), one object is
// displaced (a nightstand moved into the middle of the room, or a bed pushed through a wall,
// alternately), and the displaced object must be the lowest-scoring object (Sampler::object_scores)
// in at least 80% of them. A missing model is a failure, not a skip: the shipped model is part of
// the product.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include "layout/geometry.h"
#include "layout/room_type.h"
#include "sample/sampler.h"
#include "sample_test_util.h"
#include "synth/synth.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;

bool is_bed(const std::string& label) {
  return label == "double_bed" || label == "single_bed" || label == "kids_bed";
}

// Moves object i to the middle of the floor's bounding box.
void move_to_middle(Layout& l, size_t i) {
  const Bounds2 b = l.floor.bounds();
  l.objects[i].position.x = static_cast<float>((b.min_x + b.max_x) / 2);
  l.objects[i].position.z = static_cast<float>((b.min_z + b.max_z) / 2);
}

// Pushes object i backwards (against its front direction) until at least 40% of its
// footprint is outside the floor, staying inside the model's position bounds.
bool push_through_wall(Layout& l, size_t i, const AttrBounds& bounds) {
  Object& o = l.objects[i];
  const Vec2 front = front_direction(o.yaw);
  const Object start = o;
  for (double d = 0.05; d < 3.0; d += 0.05) {
    o.position.x = static_cast<float>(start.position.x - front.x * d);
    o.position.z = static_cast<float>(start.position.z - front.z * d);
    if (!bounds.contains(kTx, o.position.x) || !bounds.contains(kTz, o.position.z)) break;
    if (outside_area(o, l.floor) >= 0.4 * footprint_area(o)) return true;
  }
  o = start;
  return false;
}

TEST(OutlierTest, DisplacedObjectIsTheTopRankedOutlierIn80PercentOf50TestRooms) {
  const fs::path model_path = test::shipped_bedroom_model();
  if (!fs::exists(model_path)) {
    FAIL() << "the shipped model is missing: " << model_path
           << " (commit models/bedroom.pt, or set COFS_TEST_BEDROOM_MODEL to a checkpoint)";
  }
  LoadedModel m = load_checkpoint(model_path, torch::kCPU);
  Sampler sampler(m, torch::kCPU);
  const RoomType& rt = room_type("bedroom");

  int cases = 0, hits = 0, night_cases = 0, night_hits = 0, bed_cases = 0, bed_hits = 0;
  double rank_sum = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (uint64_t r = 0; r < 500 && cases < 50; ++r) {
    Layout l = synth_room(rt, 12345, r);
    if (l.objects.size() < 3 || static_cast<int>(l.objects.size()) > m.meta.config.max_objects)
      continue;
    // Alternate the two displacements; fall back to the other when the room lacks one.
    int night = -1, bed = -1;
    for (size_t i = 0; i < l.objects.size(); ++i) {
      if (night < 0 && l.objects[i].label == "nightstand") night = static_cast<int>(i);
      if (bed < 0 && is_bed(l.objects[i].label)) bed = static_cast<int>(i);
    }
    const bool want_night = cases % 2 == 0;
    int target = -1;
    bool nightstand = false;
    if ((want_night || bed < 0) && night >= 0) {
      move_to_middle(l, static_cast<size_t>(night));
      target = night;
      nightstand = true;
    } else if (bed >= 0 && push_through_wall(l, static_cast<size_t>(bed), m.meta.bounds)) {
      target = bed;
    } else if (night >= 0) {
      move_to_middle(l, static_cast<size_t>(night));
      target = night;
      nightstand = true;
    }
    if (target < 0) continue;
    const auto scores = sampler.object_scores(l);
    int rank = 0;
    for (const auto& s : scores) {
      if (s.index != target &&
          s.log_likelihood < scores[static_cast<size_t>(target)].log_likelihood)
        ++rank;
    }
    ++cases;
    rank_sum += rank;
    hits += rank == 0;
    (nightstand ? night_cases : bed_cases) += 1;
    (nightstand ? night_hits : bed_hits) += rank == 0;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(cases, 50) << "not enough test rooms with a nightstand or a bed";
  const double rate = static_cast<double>(hits) / cases;
  std::cout << "outliers (" << model_path << "): displaced object ranked lowest in " << hits << "/"
            << cases << " rooms (" << 100.0 * rate << " %); nightstand to the middle " << night_hits
            << "/" << night_cases << ", bed through a wall " << bed_hits << "/" << bed_cases
            << "; mean rank " << rank_sum / cases << "; " << seconds << " s\n";
  EXPECT_GE(rate, 0.8);
}

}  // namespace
}  // namespace cofs
