// The shared plausibility tests (layout/plausibility.h) on hand-made boxes, and that the
// rules checker reports exactly what they decide.
#include "layout/plausibility.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/constants.h"
#include "layout/geometry.h"
#include "layout/room_type.h"
#include "synth/rules.h"

namespace cofs {
namespace {

// A box with its bottom `bottom` metres above the floor, 1 m tall.
Object box(double x, double z, double hx, double hz, double bottom = 0.0,
           const char* label = "cabinet") {
  Object o;
  o.label = label;
  o.position = {static_cast<float>(x), static_cast<float>(bottom + 0.5), static_cast<float>(z)};
  o.half_size = {static_cast<float>(hx), 0.5f, static_cast<float>(hz)};
  o.yaw = 0.0f;
  return o;
}

const FloorPlan& room() {  // 4 x 4 m
  static const FloorPlan f = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  return f;
}

TEST(Plausibility, OverlapLimitIsFivePercentOfTheSmallerFootprintOrOneSquareDecimetre) {
  // 2 x 2 m and 1 x 1 m footprints: 5% of 1 m^2.
  EXPECT_NEAR(overlap_limit(box(0, 0, 1, 1), box(0, 0, 0.5, 0.5)), 0.05, 1e-6);
  // 0.2 x 0.2 m: 5% is 0.002 m^2, under the 0.01 m^2 floor.
  EXPECT_NEAR(overlap_limit(box(0, 0, 1, 1), box(0, 0, 0.1, 0.1)), kOverlapArea, 1e-9);
  // Symmetric.
  EXPECT_DOUBLE_EQ(overlap_limit(box(0, 0, 0.5, 0.5), box(0, 0, 1, 1)),
                   overlap_limit(box(0, 0, 1, 1), box(0, 0, 0.5, 0.5)));
}

TEST(Plausibility, OnFloorTestsCornerDistanceAndOutsideShare) {
  double d = -1, a = -1;
  EXPECT_TRUE(on_floor(box(0, 0, 0.5, 0.5), room(), &d, &a));
  EXPECT_NEAR(d, 0.0, 1e-9);
  EXPECT_NEAR(a, 0.0, 1e-9);
  // A 0.4 m deep nightstand 0.09 m into the wall: the corners are within 0.1 m, but 22%
  // of the footprint is outside.
  const Object into_wall = box(0, 2.0 - 0.2 + 0.09, 0.25, 0.2);
  EXPECT_FALSE(on_floor(into_wall, room(), &d, &a));
  EXPECT_NEAR(d, 0.09, 1e-5);
  EXPECT_NEAR(a / footprint_area(into_wall), 0.09 / 0.4, 1e-4);
  // A 2 m long sofa 0.05 m out: 2.5% of its footprint, corners within 0.1 m.
  EXPECT_TRUE(on_floor(box(0, 2.0 - 1.0 + 0.05, 1.0, 1.0), room()));
  // A corner 0.15 m out fails whatever the share.
  EXPECT_FALSE(on_floor(box(0, 2.0 - 1.5 + 0.15, 1.9, 1.5), room()));
}

TEST(Plausibility, BottomHeight) {
  EXPECT_NEAR(bottom_height(box(0, 0, 1, 1, 0.0)), 0.0, 1e-6);
  EXPECT_NEAR(bottom_height(box(0, 0, 1, 1, -0.2)), -0.2, 1e-6);
}

Object turned(Object o, double yaw) {
  o.yaw = static_cast<float>(yaw);
  return o;
}

TEST(Plausibility, AgainstAWallNeedsTheBackAtTheWall) {
  // A 0.4 m deep cabinet with its back (local -z; yaw 0 faces +z) on the wall z = -2.
  double worst = -1;
  EXPECT_TRUE(against_wall(box(0, -1.8, 0.5, 0.2), room(), &worst));
  EXPECT_NEAR(worst, 0.0, 1e-5);
  // Turned round: the front is at the wall, the back 0.4 m into the room.
  EXPECT_FALSE(against_wall(turned(box(0, -1.8, 0.5, 0.2), kPi), room(), &worst));
  EXPECT_NEAR(worst, 0.4, 1e-5);
  // 0.1 m off the wall passes, 0.2 m does not.
  EXPECT_TRUE(against_wall(box(0, -1.7, 0.5, 0.2), room()));
  EXPECT_FALSE(against_wall(box(0, -1.6, 0.5, 0.2), room(), &worst));
  EXPECT_NEAR(worst, 0.2, 1e-5);
  // Along the wall x = 2, facing -x (yaw -pi/2).
  EXPECT_TRUE(against_wall(turned(box(1.8, 0, 0.5, 0.2), -kPi / 2), room()));
  EXPECT_FALSE(against_wall(turned(box(1.8, 0, 0.5, 0.2), kPi / 2), room()));
}

TEST(Plausibility, AChairFacesItsTable) {
  // A 1.2 x 0.8 m table at the origin; a 0.4 x 0.4 m chair 0.3 m from its +z edge.
  const std::vector<Object> objs = {box(0, 0, 0.6, 0.4, 0.0, "dining_table"),
                                    turned(box(0, 0.7, 0.2, 0.2, 0.0, "dining_chair"), kPi),
                                    box(1.5, 1.5, 0.2, 0.2, 0.0, "dining_chair")};
  EXPECT_EQ(table_of_chair(objs[1], objs), 0);
  EXPECT_NEAR(chair_table_angle(objs[1], objs[0]), 0.0, 1e-3);
  // Turned a quarter: 90 degrees away, past the 60 allowed; turned round: 180.
  EXPECT_NEAR(chair_table_angle(turned(objs[1], kPi / 2), objs[0]), 90.0, 1e-3);
  EXPECT_NEAR(chair_table_angle(turned(objs[1], 0.0), objs[0]), 180.0, 1e-3);
  // 0.9 m from the table (more than 0.5 m): no table of its own.
  EXPECT_EQ(table_of_chair(objs[2], objs), -1);
}

TEST(Plausibility, ANightstandStandsBesideTheHeadOfTheBed) {
  // A 1.6 x 2 m bed against the wall z = -2 (head at -z); nightstands 0.1 m beside it.
  const Object bed = box(0, -1.0, 0.8, 1.0, 0.0, "double_bed");
  EXPECT_TRUE(nightstand_beside(box(1.1, -1.7, 0.2, 0.2, 0.0, "nightstand"), bed));
  // At the foot of the bed, or 1 m away from its side: not beside the head.
  EXPECT_FALSE(nightstand_beside(box(1.1, -0.3, 0.2, 0.2, 0.0, "nightstand"), bed));
  EXPECT_FALSE(nightstand_beside(box(1.8, -1.7, 0.2, 0.2, 0.0, "nightstand"), bed));
}

TEST(Plausibility, ASofaFacesTheTv) {
  // A sofa at z = -1.5 facing +z (yaw 0), a TV stand 3 m in front of it.
  const Object sofa = box(0, -1.5, 1.0, 0.4, 0.0, "multi_seat_sofa");
  EXPECT_TRUE(seat_faces_tv(sofa, box(0, 1.5, 0.6, 0.2, 0.0, "tv_stand")));
  // 40 degrees off its front passes, 50 does not (kTvAngle = 45).
  const double d = 3.0;
  auto tv_at = [&](double deg) {
    const double a = deg * kPi / 180.0;
    return box(d * std::sin(a), -1.5 + d * std::cos(a), 0.6, 0.2, 0.0, "tv_stand");
  };
  EXPECT_TRUE(seat_faces_tv(sofa, tv_at(40)));
  EXPECT_FALSE(seat_faces_tv(sofa, tv_at(50)));
  EXPECT_FALSE(seat_faces_tv(turned(sofa, kPi), tv_at(0)));
}

TEST(Plausibility, LampHeights) {
  Object lamp = box(0, 0, 0.3, 0.3);
  lamp.half_size.y = 0.1f;
  lamp.position.y = 2.7f;  // 2.6 .. 2.8 m
  lamp.label = "ceiling_lamp";
  EXPECT_TRUE(lamp_height_ok(lamp));
  lamp.position.y = 1.7f;  // 1.6 .. 1.8 m: its top under 2 m, its bottom under 1.8 m
  EXPECT_FALSE(lamp_height_ok(lamp));
  lamp.label = "pendant_lamp";
  lamp.half_size.y = 0.5f;
  lamp.position.y = 2.2f;  // 1.7 .. 2.7 m
  EXPECT_TRUE(lamp_height_ok(lamp));
  lamp.position.y = 3.8f;  // top 4.3 m: above the 4 m ceiling
  EXPECT_FALSE(lamp_height_ok(lamp));
  // Not a lamp: no lamp test.
  EXPECT_TRUE(lamp_height_ok(box(0, 0, 0.3, 0.3, 3.0)));
  EXPECT_TRUE(may_hang_on_wall("shelf"));
  EXPECT_FALSE(may_hang_on_wall("dining_chair"));
}

// check_layout's overlap, outside_floor, below_floor and relation rules follow the same tests.
TEST(Plausibility, RulesCheckerAgreesWithTheTests) {
  auto broken = [](const Layout& l, const std::string& rule) {
    for (const auto& v : check_layout(l).violations) {
      if (v.rule == rule) return true;
    }
    return false;
  };
  Layout l;
  l.room_type = "bedroom";
  l.floor = room();
  const Object a = box(-1, 0, 0.5, 0.5);
  const double limit = overlap_limit(a, box(0, 0, 0.5, 0.5));
  // Overlap just under / just over the limit: the second box slides along x.
  const double under = 1.0 - 0.9 * limit, over = 1.0 - 1.1 * limit;  // overlap = 1 - dx
  l.objects = {a, box(-1 + under, 0, 0.5, 0.5)};
  EXPECT_FALSE(broken(l, "overlap"));
  l.objects = {a, box(-1 + over, 0, 0.5, 0.5)};
  EXPECT_TRUE(broken(l, "overlap"));
  l.objects = {box(0, 2.0 - 0.2 + 0.09, 0.25, 0.2)};
  EXPECT_TRUE(broken(l, "outside_floor"));
  l.objects = {box(0, 0, 0.5, 0.5, -0.04)};
  EXPECT_FALSE(broken(l, "below_floor"));
  l.objects = {box(0, 0, 0.5, 0.5, -0.06)};
  EXPECT_TRUE(broken(l, "below_floor"));
  Object lamp = box(0, 0, 0.3, 0.3, 0.0, "pendant_lamp");
  lamp.position.y = 2.2f;
  lamp.half_size.y = 0.5f;
  l.objects = {lamp};
  EXPECT_FALSE(broken(l, "lamp_height"));
  l.objects[0].position.y = 3.8f;
  EXPECT_TRUE(broken(l, "lamp_height"));
  // The relation rules.
  l.objects = {box(0, -1.8, 0.5, 0.2, 0.0, "wardrobe")};
  EXPECT_FALSE(broken(l, "wall_objects_against_wall"));
  l.objects = {turned(box(0, -1.8, 0.5, 0.2, 0.0, "wardrobe"), kPi)};
  EXPECT_TRUE(broken(l, "wall_objects_against_wall"));
  l.objects = {box(0, 0, 0.6, 0.4, 0.0, "dining_table"),
               turned(box(0, 0.7, 0.2, 0.2, 0.0, "dining_chair"), kPi)};
  EXPECT_FALSE(broken(l, "chair_faces_table"));
  l.objects[1].yaw = static_cast<float>(kPi / 2);
  EXPECT_TRUE(broken(l, "chair_faces_table"));
  l.objects = {box(0, -1.0, 0.8, 1.0, 0.0, "double_bed"),
               box(1.1, -1.7, 0.2, 0.2, 0.0, "nightstand")};
  EXPECT_FALSE(broken(l, "nightstand_near_bed"));
  l.objects[1].position.z = -0.3f;
  EXPECT_TRUE(broken(l, "nightstand_near_bed"));
  l.objects = {box(0, -1.5, 1.0, 0.4, 0.0, "multi_seat_sofa"),
               turned(box(0, 1.8, 0.6, 0.2, 0.0, "tv_stand"), kPi)};
  EXPECT_FALSE(broken(l, "sofa_faces_tv"));
  l.objects[0].yaw = static_cast<float>(kPi / 2);
  EXPECT_TRUE(broken(l, "sofa_faces_tv"));
}

}  // namespace
}  // namespace cofs
