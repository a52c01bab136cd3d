#include "layout/geometry.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/constants.h"
#include "core/error.h"
#include "layout/room_type.h"

namespace cofs {
namespace {

Object box(double x, double z, double hx, double hz, double yaw, const char* label = "cabinet") {
  Object o;
  o.label = label;
  o.position = {static_cast<float>(x), 0.5f, static_cast<float>(z)};
  o.half_size = {static_cast<float>(hx), 0.5f, static_cast<float>(hz)};
  o.yaw = static_cast<float>(yaw);
  return o;
}

TEST(Geometry, FrontDirectionFollowsYaw) {
  const Vec2 f0 = front_direction(0.0);
  EXPECT_NEAR(f0.x, 0.0, 1e-12);
  EXPECT_NEAR(f0.z, 1.0, 1e-12);
  const Vec2 f90 = front_direction(kPi / 2);
  EXPECT_NEAR(f90.x, 1.0, 1e-12);
  // The local +z corner of a rotated footprint is where the front points.
  const Vec2 r = rotate_yaw({0.0, 1.0}, kPi / 2);
  EXPECT_NEAR(r.x, f90.x, 1e-12);
  EXPECT_NEAR(r.z, f90.z, 1e-12);
}

TEST(Geometry, OverlapAreaOfAxisAlignedBoxes) {
  EXPECT_NEAR(overlap_area(box(0, 0, 1, 1, 0), box(1, 0, 1, 1, 0)), 2.0, 1e-9);
  EXPECT_NEAR(overlap_area(box(0, 0, 1, 1, 0), box(3, 0, 1, 1, 0)), 0.0, 1e-12);
  EXPECT_NEAR(overlap_area(box(0, 0, 1, 1, 0), box(0, 0, 0.5, 0.5, 0.3)), 1.0, 1e-9);
}

TEST(Geometry, OverlapOfRotatedSquareIsOctagon) {
  // A unit square and the same square rotated by 45 degrees overlap in a regular octagon.
  const double a = overlap_area(box(0, 0, 1, 1, 0), box(0, 0, 1, 1, kPi / 4));
  EXPECT_NEAR(a, 8.0 * (std::sqrt(2.0) - 1.0), 1e-9);
}

TEST(Geometry, OutsideAreaAndDistance) {
  const FloorPlan f = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  EXPECT_NEAR(outside_area(box(0, 0, 1, 1, 0), f), 0.0, 1e-9);
  EXPECT_NEAR(outside_area(box(2, 0, 1, 1, 0), f), 2.0, 1e-9);
  EXPECT_NEAR(outside_distance(box(2.5, 0, 1, 1, 0), f), 1.5, 1e-9);
  EXPECT_TRUE(f.contains({1.9, -1.9}));
  EXPECT_FALSE(f.contains({2.1, 0}));
}

TEST(FloorPlanTest, FromPointsRejectsBadRings) {
  EXPECT_THROW(FloorPlan::from_points({{0, 0}, {1, 0}}), InputError);
  EXPECT_THROW(FloorPlan::from_points({{0, 0}, {1, 1}, {1, 0}, {0, 1}}), InputError);  // bow tie
  EXPECT_THROW(FloorPlan::from_points({{0, 0}, {1, 0}, {2, 0}}), InputError);          // no area
  EXPECT_THROW(FloorPlan::from_points({{0, 0}, {NAN, 0}, {1, 1}}), InputError);
  const FloorPlan cw = FloorPlan::from_points({{0, 0}, {0, 1}, {1, 1}, {1, 0}});
  EXPECT_GT(signed_area(cw.polygons[0].outer), 0.0);  // stored counter-clockwise
}

TEST(FloorPlanTest, TrianglesRoundTripForLShape) {
  const FloorPlan l = FloorPlan::from_points({{0, 0}, {4, 0}, {4, 2}, {2, 2}, {2, 4}, {0, 4}},
                                             Vec3{10.0f, 0.0f, -5.0f});
  EXPECT_NEAR(l.area(), 12.0, 1e-9);
  std::vector<std::array<double, 3>> v;
  std::vector<std::array<int64_t, 3>> faces;
  l.to_triangles(v, faces);
  EXPECT_EQ(faces.size(), 4u);
  EXPECT_NEAR(v[0][0], 10.0, 1e-9);  // world coordinates
  const FloorPlan back = FloorPlan::from_triangles(v, faces, l.centroid);
  ASSERT_EQ(back.polygons.size(), 1u);
  EXPECT_NEAR(back.area(), 12.0, 1e-6);
  EXPECT_EQ(back.polygons[0].outer.size(), 6u);
}

TEST(FloorPlanTest, FromTrianglesRejectsBadIndex) {
  std::vector<std::array<double, 3>> v = {{0, 0, 0}, {1, 0, 0}, {0, 0, 1}};
  EXPECT_THROW(FloorPlan::from_triangles(v, {{0, 1, 3}}, {}), InputError);
}

TEST(RoomTypeTest, TablesMatchAtiss) {
  EXPECT_EQ(room_type("bedroom").n_object_types(), 21);
  EXPECT_EQ(room_type("livingroom").n_object_types(), 24);
  EXPECT_EQ(room_type("diningroom").n_object_types(), 24);
  EXPECT_EQ(room_type("library").n_object_types(), 25);
  EXPECT_EQ(room_type("library").class_index("tv_stand"), -1);
  EXPECT_EQ(room_type("bedroom").class_labels().back(), "end");
  EXPECT_FLOAT_EQ(room_type("living").room_side, 6.2f);
  EXPECT_THROW(room_type("kitchen"), InputError);
  EXPECT_THROW(room_type("bedroom").require_class("piano"), InputError);
}

TEST(LayoutTest, WrapAngle) {
  EXPECT_NEAR(wrap_angle(static_cast<float>(3 * kPi / 2)), -kPi / 2, 1e-5);
  EXPECT_NEAR(wrap_angle(0.5f), 0.5f, 1e-6);
}

}  // namespace
}  // namespace cofs

namespace cofs {
namespace {

// Issue 13: a symmetric bowtie has zero signed area (its lobes cancel) and was reported
// as "zero area"; it is self-intersecting. Collinear points still have zero area.
TEST(FloorPlanTest, BowtieIsSelfIntersectingNotZeroArea) {
  auto message = [](const std::vector<Vec2>& pts) {
    try {
      FloorPlan::from_points(pts);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message({{0, 0}, {2, 2}, {2, 0}, {0, 2}}), "floor plan: polygon is self-intersecting");
  EXPECT_EQ(message({{0, 0}, {1, 1}, {1, 0}, {0, 1}}), "floor plan: polygon is self-intersecting");
  EXPECT_EQ(message({{0, 0}, {1, 1}, {2, 2}}), "floor plan: polygon has zero area");
  EXPECT_EQ(message({{0, 0}, {2, 0}, {1, 0}}), "floor plan: polygon has zero area");
  EXPECT_EQ(message({{0, 0}, {1, 0}, {1, 1e-8}, {0, 1e-8}}), "floor plan: polygon has zero area");
}

TEST(FloorPlanTest, FromTrianglesOfConcatenatedMeshesWithDuplicateVertices) {
  // Two floor pieces (a 2x1 and a 1x1 square) with their own copies of shared vertices,
  // one triangle clockwise: one L-shaped polygon of area 3.
  std::vector<std::array<double, 3>> v = {{0, 0, 0}, {2, 0, 0}, {2, 0, 1}, {0, 0, 1},
                                          {0, 0, 1}, {1, 0, 1}, {1, 0, 2}, {0, 0, 2}};
  std::vector<std::array<int64_t, 3>> f = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 7, 6}};
  const FloorPlan p = FloorPlan::from_triangles(v, f, Vec3{1.0f, 0.0f, 1.0f});
  ASSERT_EQ(p.polygons.size(), 1u);
  EXPECT_NEAR(p.area(), 3.0, 1e-9);
  EXPECT_EQ(p.polygons[0].outer.size(), 6u);
  EXPECT_TRUE(p.contains({-0.5, 0.5}));  // centred frame
  EXPECT_FALSE(p.contains({0.5, 0.5}));  // the missing corner
}

TEST(FloorPlanTest, FromTrianglesKeepsHolesAndOverlapsFallBackToUnion) {
  // A 3x3 square with a 1x1 hole, as 8 triangles around the hole.
  std::vector<std::array<double, 3>> v = {{0, 0, 0}, {3, 0, 0}, {3, 0, 3}, {0, 0, 3},
                                          {1, 0, 1}, {2, 0, 1}, {2, 0, 2}, {1, 0, 2}};
  std::vector<std::array<int64_t, 3>> f = {{0, 1, 5}, {0, 5, 4}, {1, 2, 6}, {1, 6, 5},
                                           {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  const FloorPlan p = FloorPlan::from_triangles(v, f, {});
  ASSERT_EQ(p.polygons.size(), 1u);
  EXPECT_EQ(p.polygons[0].holes.size(), 1u);
  EXPECT_NEAR(p.area(), 8.0, 1e-9);
  // Two overlapping triangles: not a mesh, the union is used.
  std::vector<std::array<double, 3>> w = {{0, 0, 0}, {2, 0, 0}, {0, 0, 2}, {2, 0, 2}};
  const FloorPlan u = FloorPlan::from_triangles(w, {{0, 1, 2}, {0, 1, 3}}, {});
  EXPECT_NEAR(u.area(), 3.0, 1e-9);
}

TEST(Geometry, RayDistanceToBoundary) {
  const FloorPlan f = FloorPlan::from_points({{-2, -1}, {2, -1}, {2, 1}, {-2, 1}});
  EXPECT_NEAR(ray_distance_to_boundary(f, {0, 0}, {1, 0}), 2.0, 1e-9);
  EXPECT_NEAR(ray_distance_to_boundary(f, {0.5, 0}, {-1, 0}), 2.5, 1e-9);
  EXPECT_NEAR(ray_distance_to_boundary(f, {0, 0.25}, {0, 1}), 0.75, 1e-9);
  const double d = std::sqrt(0.5);
  EXPECT_NEAR(ray_distance_to_boundary(f, {0, 0}, {d, d}), std::sqrt(2.0), 1e-9);
  EXPECT_TRUE(std::isinf(ray_distance_to_boundary(f, {5, 0}, {1, 0})));  // outside, pointing away
}

TEST(Geometry, BackFacesNearestWall) {
  // A 4 x 3 room; a wardrobe (2 m wide, 0.6 m deep) against the wall z = -1.5.
  const FloorPlan f = FloorPlan::from_points({{-2, -1.5}, {2, -1.5}, {2, 1.5}, {-2, 1.5}});
  EXPECT_TRUE(back_faces_nearest_wall(box(0, -1.2, 1.0, 0.3, 0.0, "wardrobe"),
                                      f));  // faces +z, into the room
  EXPECT_FALSE(
      back_faces_nearest_wall(box(0, -1.2, 1.0, 0.3, kPi, "wardrobe"), f));  // faces the wall
  EXPECT_FALSE(
      back_faces_nearest_wall(box(0, -1.2, 0.3, 1.0, kPi / 2, "wardrobe"), f));  // side to the wall
  // A bed in a corner: head against x = -2 (front +x), a side against z = -1.5 too.
  EXPECT_TRUE(back_faces_nearest_wall(box(-1.0, -0.7, 0.8, 1.0, kPi / 2, "double_bed"), f));
  EXPECT_FALSE(back_faces_nearest_wall(box(-1.0, -0.7, 0.8, 1.0, -kPi / 2, "double_bed"), f));
  // Centre outside the floor: not facing anything.
  EXPECT_FALSE(back_faces_nearest_wall(box(3, 0, 0.5, 0.3, 0.0), f));
  EXPECT_TRUE(is_wall_standing("wardrobe"));
  EXPECT_TRUE(is_wall_standing("double_bed"));
  EXPECT_FALSE(is_wall_standing("nightstand"));
}

}  // namespace
}  // namespace cofs

namespace cofs {
namespace {

TEST(Geometry, YawOffWallsIsTheTurnFromTheNearestWallDirection) {
  const FloorPlan rect = FloorPlan::from_points({{-2, -1.5}, {2, -1.5}, {2, 1.5}, {-2, 1.5}});
  EXPECT_NEAR(yaw_off_walls(0.0, rect), 0.0, 1e-12);
  EXPECT_NEAR(yaw_off_walls(0.03, rect), 0.03, 1e-12);
  EXPECT_NEAR(yaw_off_walls(-0.03, rect), -0.03, 1e-12);
  EXPECT_NEAR(yaw_off_walls(kPi / 2 + 0.02, rect), 0.02, 1e-12);
  EXPECT_NEAR(yaw_off_walls(kPi - 0.01, rect), -0.01, 1e-12);
  EXPECT_NEAR(yaw_off_walls(-kPi + 0.01, rect), 0.01, 1e-12);
  EXPECT_NEAR(yaw_off_walls(kPi / 4 - 0.01, rect), kPi / 4 - 0.01, 1e-12);
  EXPECT_NEAR(yaw_off_walls(kPi / 4 + 0.01, rect), -(kPi / 4 - 0.01), 1e-12);
  // A room turned by 30 degrees: its walls' directions turn with it.
  const double t = 30.0 * kPi / 180.0;
  const FloorPlan turned = rect.rotated(t);
  EXPECT_NEAR(yaw_off_walls(t + 0.02, turned), 0.02, 1e-9);
  EXPECT_NEAR(yaw_off_walls(t - kPi / 2 - 0.02, turned), -0.02, 1e-9);
  // A room with a 45-degree wall: either set of directions counts, the nearer wins.
  const FloorPlan bay =
      FloorPlan::from_points({{-2, -1.5}, {2, -1.5}, {2, 0.5}, {1, 1.5}, {-2, 1.5}});
  EXPECT_NEAR(yaw_off_walls(kPi / 4 + 0.02, bay), 0.02, 1e-9);
  EXPECT_NEAR(yaw_off_walls(0.02, bay), 0.02, 1e-9);
  // Edges shorter than kWallEdgeMin (a chamfered corner) give no direction.
  const FloorPlan chamfer =
      FloorPlan::from_points({{-2, -1.5}, {2, -1.5}, {2, 1.4}, {1.9, 1.5}, {-2, 1.5}});
  EXPECT_NEAR(yaw_off_walls(kPi / 4, chamfer), kPi / 4, 1e-9);
  EXPECT_EQ(yaw_off_walls(0.3, FloorPlan{}), 0.0);
}

}  // namespace
}  // namespace cofs
