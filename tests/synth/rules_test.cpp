// Tests of the rules checker: a well-furnished room passes; constructed violations (a
// nightstand in the middle of the room, a bed pushed through a wall, two overlapping
// wardrobes, a chair facing away from its table, ...) are detected; bad values never
// crash it.
#include "synth/rules.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "layout/room_type.h"

namespace cofs {
namespace {

constexpr float kPi = 3.14159265f;

Object box(const char* label, float x, float z, float hx, float hy, float hz, float yaw) {
  Object o;
  o.label = label;
  o.position = {x, hy, z};
  o.half_size = {hx, hy, hz};
  o.yaw = yaw;
  return o;
}

// A 4 x 4 m bedroom: bed against the z = -2 wall (facing +z), nightstands beside its
// head, a wardrobe on the x = 2 wall facing -x, a ceiling lamp.
Layout bedroom() {
  Layout l;
  l.room_type = "bedroom";
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  l.objects.push_back(box("double_bed", 0.0f, -2.0f + 1.05f, 0.9f, 0.5f, 1.05f, 0.0f));
  l.objects.push_back(box("nightstand", -1.2f, -2.0f + 0.22f, 0.25f, 0.25f, 0.22f, 0.0f));
  l.objects.push_back(box("nightstand", 1.2f, -2.0f + 0.22f, 0.25f, 0.25f, 0.22f, 0.0f));
  l.objects.push_back(box("wardrobe", 2.0f - 0.3f, 1.0f, 0.8f, 1.1f, 0.3f, -kPi / 2));
  Object lamp = box("ceiling_lamp", 0.0f, 0.0f, 0.3f, 0.1f, 0.3f, 0.0f);
  lamp.position.y = 2.7f;
  l.objects.push_back(lamp);
  return l;
}

// A 5 x 5 m dining room: a table with four chairs facing it.
Layout dining() {
  Layout l;
  l.room_type = "diningroom";
  l.floor = FloorPlan::from_points({{-2.5, -2.5}, {2.5, -2.5}, {2.5, 2.5}, {-2.5, 2.5}});
  l.objects.push_back(box("dining_table", 0, 0, 0.7f, 0.38f, 0.45f, 0.0f));
  l.objects.push_back(box("dining_chair", -0.35f, -0.75f, 0.22f, 0.45f, 0.25f, 0.0f));
  l.objects.push_back(box("dining_chair", 0.35f, -0.75f, 0.22f, 0.45f, 0.25f, 0.0f));
  l.objects.push_back(box("dining_chair", -0.35f, 0.75f, 0.22f, 0.45f, 0.25f, kPi));
  l.objects.push_back(box("dining_chair", 0.35f, 0.75f, 0.22f, 0.45f, 0.25f, kPi));
  return l;
}

bool breaks(const RuleReport& r, const std::string& rule, int object = -1) {
  return std::any_of(r.violations.begin(), r.violations.end(), [&](const RuleViolation& v) {
    return v.rule == rule && (object < 0 || (!v.objects.empty() && v.objects[0] == object));
  });
}

std::string list(const RuleReport& r) {
  std::string s;
  for (const auto& v : r.violations) s += v.rule + ": " + v.message + "\n";
  return s;
}

TEST(Rules, WellFurnishedRoomsPass) {
  const RuleReport b = check_layout(bedroom());
  EXPECT_TRUE(b.ok()) << list(b);
  EXPECT_DOUBLE_EQ(b.score(), 1.0);
  EXPECT_GT(b.rules_checked, 15);
  const RuleReport d = check_layout(dining());
  EXPECT_TRUE(d.ok()) << list(d);
}

TEST(Rules, NightstandInTheMiddleOfTheRoom) {
  Layout l = bedroom();
  l.objects[2].position = {0.0f, 0.25f, 1.5f};
  const RuleReport r = check_layout(l);
  EXPECT_TRUE(breaks(r, "nightstand_near_bed", 2)) << list(r);
  EXPECT_LT(r.score(), 1.0);
  EXPECT_GT(r.score(), 0.8);
}

TEST(Rules, BedPushedThroughAWall) {
  Layout l = bedroom();
  l.objects[0].position.z -= 0.6f;  // headboard 0.6 m beyond the wall
  const RuleReport r = check_layout(l);
  EXPECT_TRUE(breaks(r, "outside_floor", 0)) << list(r);
  EXPECT_TRUE(breaks(r, "bed_against_wall", 0)) << list(r);
}

TEST(Rules, BedAwayFromTheWallOrTurnedAround) {
  Layout l = bedroom();
  l.objects[0].position.z += 0.5f;
  EXPECT_TRUE(breaks(check_layout(l), "bed_against_wall", 0));
  l = bedroom();
  l.objects[0].yaw = kPi;  // foot against the wall, headboard in the room
  EXPECT_TRUE(breaks(check_layout(l), "bed_against_wall", 0));
}

TEST(Rules, TwoOverlappingWardrobes) {
  Layout l = bedroom();
  Object w = l.objects[3];
  w.position.z -= 0.5f;  // same wall, 0.5 m along it: overlaps by 1.1 x 0.6 m
  l.objects.push_back(w);
  const RuleReport r = check_layout(l);
  EXPECT_TRUE(breaks(r, "overlap", 3)) << list(r);
  EXPECT_TRUE(breaks(r, "overlap", 5)) << list(r);
  EXPECT_FALSE(breaks(r, "overlap", 0));
  // A touching pair and a lamp over furniture are fine.
  l = bedroom();
  w = l.objects[3];
  w.position.z -= 1.6f;
  l.objects.push_back(w);
  l.objects[4].position.x = 0.0f;  // the lamp hangs over the bed
  const RuleReport ok = check_layout(l);
  EXPECT_FALSE(breaks(ok, "overlap")) << list(ok);
}

TEST(Rules, WardrobeFacingTheWall) {
  Layout l = bedroom();
  l.objects[3].yaw = kPi / 2;  // front to the wall
  EXPECT_TRUE(breaks(check_layout(l), "wall_objects_against_wall", 3));
  l = bedroom();
  l.objects[3].position.x -= 1.0f;  // in the room
  EXPECT_TRUE(breaks(check_layout(l), "wall_objects_against_wall", 3));
}

TEST(Rules, ChairFacingAwayFromItsTable) {
  Layout l = dining();
  l.objects[1].yaw = kPi;  // turned its back to the table
  const RuleReport r = check_layout(l);
  EXPECT_TRUE(breaks(r, "chair_faces_table", 1)) << list(r);
  EXPECT_EQ(r.violations.size(), 1u) << list(r);
  l = dining();
  l.objects[1].yaw = 0.4f;  // 23 degrees off: still facing it
  EXPECT_TRUE(check_layout(l).ok());
  // A chair far from any table is not checked against one; it breaks chair_at_table.
  l = dining();
  l.objects[1].position = {-2.0f, 0.45f, -2.0f};
  const RuleReport far = check_layout(l);
  EXPECT_FALSE(breaks(far, "chair_faces_table"));
  EXPECT_TRUE(breaks(far, "chair_at_table", 1)) << list(far);
  EXPECT_EQ(far.violations.size(), 1u) << list(far);
}

TEST(Rules, ChairsWithoutATable) {
  Layout l = dining();
  l.objects.erase(l.objects.begin());  // the table goes, the four chairs stay
  const RuleReport r = check_layout(l);
  EXPECT_EQ(std::count_if(r.violations.begin(), r.violations.end(),
                          [](const RuleViolation& v) { return v.rule == "chair_at_table"; }),
            4)
      << list(r);
  // A desk is a table too: a chair pulled up to it passes.
  l.objects = {box("desk", 0, -2.5f + 0.3f, 0.6f, 0.38f, 0.3f, 0.0f),
               box("chair", 0, -2.5f + 0.6f + 0.3f, 0.25f, 0.45f, 0.25f, kPi)};
  EXPECT_FALSE(breaks(check_layout(l), "chair_at_table")) << list(check_layout(l));
  // ... a coffee table is not.
  l.objects[0].label = "coffee_table";
  EXPECT_TRUE(breaks(check_layout(l), "chair_at_table", 1)) << list(check_layout(l));
  // Stools and Chinese chairs are also loose seats, not only chairs of a table.
  l.objects = {box("stool", 0, 0, 0.2f, 0.25f, 0.2f, 0.0f),
               box("chinese_chair", 1, 1, 0.25f, 0.5f, 0.25f, 0.0f)};
  EXPECT_FALSE(breaks(check_layout(l), "chair_at_table"));
}

TEST(Rules, RoomLevelRules) {
  Layout l = bedroom();
  l.objects.erase(l.objects.begin());  // no bed
  const RuleReport r = check_layout(l);
  EXPECT_TRUE(breaks(r, "bed_present"));
  EXPECT_TRUE(breaks(r, "nightstand_near_bed", 0));
  l = bedroom();
  l.objects.resize(2);
  EXPECT_TRUE(breaks(check_layout(l), "object_count"));
  l = bedroom();
  l.objects.push_back(box("dining_table", -1.0f, 1.0f, 0.5f, 0.38f, 0.4f, 0.0f));
  EXPECT_TRUE(breaks(check_layout(l), "known_class", 5));
  l = dining();
  l.objects.erase(l.objects.begin());
  EXPECT_TRUE(breaks(check_layout(l), "dining_table_present"));
}

TEST(Rules, FloatingObjectsAndLampHeights) {
  Layout l = bedroom();
  l.objects[3].position.y += 0.5f;
  l.objects[4].position.y = 1.0f;  // a ceiling lamp at 1 m
  const RuleReport r = check_layout(l);
  EXPECT_TRUE(breaks(r, "floating", 3));
  EXPECT_TRUE(breaks(r, "lamp_height", 4));
  l = bedroom();
  l.objects[1].position.y = -0.2f;
  EXPECT_TRUE(breaks(check_layout(l), "below_floor", 1));
}

TEST(Rules, TvStandFacedBySofa) {
  Layout l;
  l.room_type = "livingroom";
  l.floor = FloorPlan::from_points({{-3, -2.5}, {3, -2.5}, {3, 2.5}, {-3, 2.5}});
  l.objects.push_back(box("tv_stand", 0.0f, -2.5f + 0.22f, 1.0f, 0.25f, 0.22f, 0.0f));
  l.objects.push_back(box("multi_seat_sofa", 0.0f, 2.5f - 0.45f, 1.2f, 0.4f, 0.45f, kPi));
  l.objects.push_back(box("coffee_table", 0.0f, 0.8f, 0.6f, 0.22f, 0.35f, 0.0f));
  const RuleReport ok = check_layout(l);
  EXPECT_TRUE(ok.ok()) << list(ok);
  l.objects[1].yaw = kPi / 2;
  l.objects[1].position = {2.0f, 0.4f, 1.0f};
  EXPECT_TRUE(breaks(check_layout(l), "sofa_faces_tv", 0)) << list(check_layout(l));
}

TEST(Rules, BadValuesAndMissingFloorDoNotCrash) {
  Layout l = bedroom();
  l.objects[1].position.x = std::numeric_limits<float>::quiet_NaN();
  l.objects[2].half_size.y = -1.0f;
  l.objects.push_back(Object{});  // empty label, zero size
  const RuleReport r = check_layout(l);
  EXPECT_TRUE(breaks(r, "valid_values", 1));
  EXPECT_TRUE(breaks(r, "valid_values", 2));
  EXPECT_TRUE(breaks(r, "valid_values", 5));
  l = bedroom();
  l.floor = FloorPlan{};
  const RuleReport nf = check_layout(l);
  EXPECT_TRUE(breaks(nf, "floor_plan"));
  EXPECT_GE(nf.score(), 0.0);
  const RuleReport empty = check_layout(Layout{});
  EXPECT_GE(empty.score(), 0.0);
  EXPECT_LE(empty.score(), 1.0);
}

TEST(Rules, DescriptionsCoverEveryRuleId) {
  const auto d = rule_descriptions();
  EXPECT_GE(d.size(), 15u);
  for (const char* id :
       {"overlap", "outside_floor", "bed_present", "bed_against_wall", "nightstand_near_bed",
        "wall_objects_against_wall", "chair_at_table", "chair_faces_table", "sofa_faces_tv",
        "object_count", "floating", "lamp_height"}) {
    EXPECT_TRUE(std::any_of(d.begin(), d.end(), [&](const auto& p) { return p.first == id; }))
        << id;
  }
}

}  // namespace
}  // namespace cofs
