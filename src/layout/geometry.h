// 2D geometry of layouts in the x-z plane: box footprints, overlaps, the part of a
// footprint outside the floor plan. Boost.Geometry does the polygon booleans; the
// rectangle-rectangle overlap (the hot path of synthesis and scoring) is a convex clip.
#pragma once

#include <array>
#include <vector>

#include "layout/layout.h"

namespace cofs {

using Footprint = std::array<Vec2, 4>;  // corners, counter-clockwise in (x, z)

// Rotates a local (x, z) offset by yaw about +y: (c*x + s*z, -s*x + c*z).
Vec2 rotate_yaw(Vec2 local, double yaw);
// Unit vector the object's front faces: (sin yaw, cos yaw).
Vec2 front_direction(double yaw);

Footprint footprint(const Object& o);
// Footprint of a box given by centre, half extents (x, z) and yaw.
Footprint footprint(Vec2 centre, double half_x, double half_z, double yaw);

double footprint_area(const Object& o);
// Area of the intersection of two footprints (convex polygons).
double overlap_area(const Footprint& a, const Footprint& b);
double overlap_area(const Object& a, const Object& b);
// Overlap of the vertical extents [y - h, y + h] of two objects, metres (>= 0).
double vertical_overlap(const Object& a, const Object& b);
// Area of an object's footprint that lies outside the floor plan.
double outside_area(const Object& o, const FloorPlan& floor);
// Largest distance of a footprint corner outside the floor plan (0 when inside).
double outside_distance(const Object& o, const FloorPlan& floor);
// Distance from a point to the floor boundary.
double distance_to_boundary(const FloorPlan& floor, Vec2 p);
// Distance from p along the unit direction `dir` to the first crossing of the floor
// boundary (infinity when the ray crosses none).
double ray_distance_to_boundary(const FloorPlan& floor, Vec2 p, Vec2 dir);
// Orientation check: the gaps between the object's footprint and the floor boundary,
// measured from its centre along its four local axes (back, front, left, right), and
// whether the back gap is the smallest (within `tolerance` metres), i.e. the object
// turns its back to its nearest wall. False when the centre is outside the floor.
bool back_faces_nearest_wall(const Object& o, const FloorPlan& floor, double tolerance = 0.05);

// How far `yaw` is turned off the floor plan's wall directions: the signed angle d in
// (-pi/4, pi/4] with yaw - d a direction of a boundary edge of at least kWallEdgeMin
// metres plus a multiple of a quarter turn, the smallest |d| over the edges (an object
// with its back or a side to a wall has d = 0). 0 for an empty floor.
inline constexpr double kWallEdgeMin = 0.25;
double yaw_off_walls(double yaw, const FloorPlan& floor);

// Shoelace area of an open ring: positive when counter-clockwise in (x, z).
double signed_area(const std::vector<Vec2>& ring);
// True if no two non-adjacent edges of the open ring intersect.
bool is_simple_ring(const std::vector<Vec2>& ring);

}  // namespace cofs
