// Tests of the synthetic dataset generator: determinism, floor plans within the room
// type's limits, furnishing rules (the generator passes its own rules checker), class
// frequencies and object counts.
#include "synth/synth.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "layout/geometry.h"
#include "synth/rules.h"

namespace cofs {
namespace {

bool same(const Layout& a, const Layout& b) {
  if (a.scene_id != b.scene_id || a.objects.size() != b.objects.size()) return false;
  for (size_t i = 0; i < a.objects.size(); ++i) {
    const Object &x = a.objects[i], &y = b.objects[i];
    if (x.label != y.label || x.position.x != y.position.x || x.position.y != y.position.y ||
        x.position.z != y.position.z || x.half_size.x != y.half_size.x || x.yaw != y.yaw) {
      return false;
    }
  }
  return a.floor.polygons.size() == b.floor.polygons.size() &&
         a.floor.polygons[0].outer.size() == b.floor.polygons[0].outer.size();
}

TEST(Synth, DeterministicAndThreadIndependent) {
  const RoomType& rt = room_type("bedroom");
  const auto one = synth_rooms(rt, 7, 40, 1);
  const auto four = synth_rooms(rt, 7, 40, 4);
  ASSERT_EQ(one.size(), 40u);
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_TRUE(same(one[i], four[i])) << i;
    EXPECT_TRUE(same(one[i], synth_room(rt, 7, i))) << i;
  }
  EXPECT_FALSE(same(synth_room(rt, 7, 0), synth_room(rt, 8, 0)));
  EXPECT_EQ(one[3].scene_id, "Bedroom-3");
  EXPECT_EQ(synth_room(room_type("livingroom"), 1, 12).scene_id, "LivingRoom-12");
}

TEST(Synth, PassesItsOwnRulesForEveryRoomType) {
  for (const RoomType& rt : all_room_types()) {
    const auto rooms = synth_rooms(rt, 1, 500, 2);
    int failed = 0;
    std::map<std::string, int> by_rule;
    for (const Layout& l : rooms) {
      const RuleReport r = check_layout(l);
      if (!r.ok()) ++failed;
      for (const auto& v : r.violations) ++by_rule[v.rule];
    }
    std::string rules;
    for (const auto& [k, v] : by_rule) rules += k + "=" + std::to_string(v) + " ";
    EXPECT_LE(failed, 2) << rt.name << ": " << rules;  // (nearly) all of 500 rooms pass
  }
}

TEST(Synth, FloorPlansWithinRoomTypeLimits) {
  for (const RoomType& rt : all_room_types()) {
    std::map<size_t, int> vertex_counts;
    for (uint64_t i = 0; i < 300; ++i) {
      const Layout l = synth_room(rt, 3, i);
      ASSERT_EQ(l.floor.polygons.size(), 1u);
      const Bounds2 b = l.floor.bounds();
      EXPECT_LE(b.width(), rt.max_extent + 1e-6) << rt.name;
      EXPECT_LE(b.depth(), rt.max_extent + 1e-6) << rt.name;
      EXPECT_LE(std::max(std::abs(b.min_x), b.max_x), rt.room_side) << rt.name;
      EXPECT_LE(std::max(std::abs(b.min_z), b.max_z), rt.room_side) << rt.name;
      // Centred on the bounding-box centre.
      EXPECT_NEAR(b.min_x + b.max_x, 0.0, 1e-6);
      EXPECT_NEAR(b.min_z + b.max_z, 0.0, 1e-6);
      EXPECT_GE(std::min(b.width(), b.depth()), 2.4) << rt.name;
      ++vertex_counts[l.floor.polygons[0].outer.size()];
      EXPECT_GE(static_cast<int>(l.objects.size()), rt.min_objects);
      EXPECT_LE(static_cast<int>(l.objects.size()), rt.max_objects);
      for (const Object& o : l.objects) EXPECT_GE(rt.class_index(o.label), 0) << o.label;
    }
    // Mostly rectangles, some L-shapes / notched rooms.
    EXPECT_GT(vertex_counts[4], 120) << rt.name;
    EXPECT_GT(vertex_counts[6] + vertex_counts[8], 40) << rt.name;
  }
}

TEST(Synth, ObjectsRestOnTheFloorAndLampsHang) {
  for (uint64_t i = 0; i < 100; ++i) {
    for (const RoomType& rt : all_room_types()) {
      for (const Object& o : synth_room(rt, 5, i).objects) {
        if (is_ceiling_object(o.label)) {
          EXPECT_GT(o.position.y - o.half_size.y, 1.2f) << o.label;
          EXPECT_GT(o.position.y, 2.0f);
        } else {
          EXPECT_FLOAT_EQ(o.position.y, o.half_size.y) << o.label;
        }
        EXPECT_GE(o.yaw, -3.1416f);
        EXPECT_LE(o.yaw, 3.1416f);
      }
    }
  }
}

TEST(Synth, ObjectCountsPerRoomType) {
  for (const RoomType& rt : all_room_types()) {
    const auto rooms = synth_rooms(rt, 2, 1000, 2);
    size_t total = 0, lo = 1000, hi = 0;
    for (const Layout& l : rooms) {
      total += l.objects.size();
      lo = std::min(lo, l.objects.size());
      hi = std::max(hi, l.objects.size());
    }
    const double mean = static_cast<double>(total) / rooms.size();
    std::printf("%s: mean %.2f objects, %zu..%zu\n", rt.name.c_str(), mean, lo, hi);
    EXPECT_GE(mean, rt.name == "library" ? 4.0 : 5.0) << rt.name;
    EXPECT_GE(static_cast<int>(lo), rt.min_objects);
    EXPECT_LE(static_cast<int>(hi), rt.max_objects);
  }
}

TEST(Synth, MainFurnitureOfEachRoomType) {
  auto count = [](const Layout& l, const char* label) {
    int n = 0;
    for (const Object& o : l.objects) n += o.label == label;
    return n;
  };
  for (uint64_t i = 0; i < 200; ++i) {
    const Layout bed = synth_room(room_type("bedroom"), 9, i);
    const int beds = count(bed, "double_bed") + count(bed, "single_bed") + count(bed, "kids_bed");
    EXPECT_TRUE(beds == 1 || (beds == 2 && count(bed, "single_bed") == 2)) << beds;  // or twin beds
    const Layout din = synth_room(room_type("diningroom"), 9, i);
    EXPECT_GE(count(din, "dining_table"), 1);
    EXPECT_GE(count(din, "dining_chair"), 2);
    const Layout liv = synth_room(room_type("livingroom"), 9, i);
    EXPECT_GE(count(liv, "multi_seat_sofa") + count(liv, "l_shaped_sofa") +
                  count(liv, "loveseat_sofa") + count(liv, "chaise_longue_sofa") +
                  count(liv, "lazy_sofa"),
              1);
  }
}

// Class frequencies and object-count histogram (printed for the record; the bounds are
// loose versions of 3D-FRONT's bedroom statistics after ATISS filtering).
TEST(Synth, BedroomStatisticsResemble3DFront) {
  const RoomType& rt = room_type("bedroom");
  const auto rooms = synth_rooms(rt, 1, 2000, 2);
  std::map<std::string, int> freq;
  std::map<size_t, int> hist;
  size_t total = 0;
  for (const Layout& l : rooms) {
    ++hist[l.objects.size()];
    total += l.objects.size();
    for (const Object& o : l.objects) ++freq[o.label];
  }
  const double mean = static_cast<double>(total) / rooms.size();
  std::printf("bedroom: mean %.2f objects\n", mean);
  for (const auto& [k, v] : hist) std::printf("  %zu objects: %d\n", k, v);
  for (const auto& [k, v] : freq)
    std::printf("  %-18s %.4f\n", k.c_str(), static_cast<double>(v) / total);
  EXPECT_GT(mean, 4.5);
  EXPECT_LT(mean, 8.5);
  auto share = [&](const char* k) { return static_cast<double>(freq[k]) / total; };
  EXPECT_GT(freq["double_bed"], freq["single_bed"] + freq["kids_bed"]);
  EXPECT_GT(share("nightstand"), 0.15);
  EXPECT_GT(share("wardrobe"), 0.08);
  EXPECT_GT(share("pendant_lamp") + share("ceiling_lamp"), 0.12);
  EXPECT_EQ(freq.size(), rt.object_types.size());  // every class occurs
}

}  // namespace
}  // namespace cofs

namespace cofs {
namespace {

// ATISS stores floors as triangles: the synthetic floors must survive the round trip.
TEST(Synth, FloorSurvivesTriangleRoundTrip) {
  for (const RoomType& rt : all_room_types()) {
    for (uint64_t i = 0; i < 2000; ++i) {
      const Layout l = synth_room(rt, i < 1000 ? 1 : 2, i % 1000 + (i < 1000 ? 3000 : 4000));
      std::vector<std::array<double, 3>> v;
      std::vector<std::array<int64_t, 3>> f;
      l.floor.to_triangles(v, f);
      const FloorPlan back = FloorPlan::from_triangles(v, f, l.floor.centroid);
      ASSERT_NEAR(back.area(), l.floor.area(), 1e-3)
          << rt.name << " " << i << " ring of " << l.floor.polygons[0].outer.size();
    }
  }
}

}  // namespace
}  // namespace cofs
