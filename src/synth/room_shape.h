// Private to src/synth: procedural floor plans (rectangles, L-shapes, notched rooms) and
// the fast geometric queries the furnishing rules need on them (walls with inward
// normals, box-inside-floor, ray casts). The floors are rectilinear simple polygons of a
// handful of vertices, so these queries are a few dozen flops each; the exact (Boost)
// versions in layout/geometry.h are what the rules checker uses.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "layout/geometry.h"
#include "layout/layout.h"
#include "layout/room_type.h"

namespace cofs::synth {

// A uniform double in [0, 1) from the top 53 bits (the same on every standard library,
// unlike std::uniform_real_distribution).
inline double u01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}
inline double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * u01(rng);
}
inline bool chance(std::mt19937_64& rng, double p) {
  return u01(rng) < p;
}
// An integer in [lo, hi].
inline int uniform_int(std::mt19937_64& rng, int lo, int hi) {
  return lo + static_cast<int>(u01(rng) * (hi - lo + 1));
}
// Index drawn with the given (unnormalised, non-negative) weights; 0 if all are zero.
size_t pick_weighted(std::mt19937_64& rng, const std::vector<double>& weights);

// One straight wall: from a to b, counter-clockwise around the floor, so the room is on
// the left; `normal` points into the room and `yaw` is the yaw whose front is `normal`.
struct Wall {
  Vec2 a, b;
  Vec2 dir;     // unit (b - a)
  Vec2 normal;  // unit, into the room
  double length = 0;
  double yaw = 0;
};

enum class ShapeKind { kRectangle, kLShape, kCornerNotch, kSideNotch };

struct RoomShape {
  ShapeKind kind = ShapeKind::kRectangle;
  std::vector<Vec2> ring;  // counter-clockwise, centred on the bounding box centre
  std::vector<Wall> walls;
  double width = 0, depth = 0;  // bounding box extents (x, z)
  // The largest axis-aligned rectangle of the room (the main part of an L or notched
  // room): centre and half extents; used to centre lamps and groups.
  Vec2 main_centre;
  double main_hx = 0, main_hz = 0;

  // Point inside or on the boundary (tolerance `eps` outward).
  bool contains(Vec2 p, double eps = 1e-6) const;
  // Footprint entirely inside the floor (touching the walls is allowed).
  bool contains(const Footprint& f) const;
  // Distance from p along unit direction d to the first wall (p inside); a large value
  // if nothing is hit.
  double ray(Vec2 p, Vec2 d) const;
  double area() const { return std::abs(signed_area(ring)); }
};

// Builds the walls and main rectangle of a counter-clockwise rectilinear ring.
RoomShape make_shape(std::vector<Vec2> ring, ShapeKind kind);

// A random floor plan for the room type (sizes per type, see room_shape.cpp).
RoomShape random_shape(const RoomType& rt, std::mt19937_64& rng);

}  // namespace cofs::synth
