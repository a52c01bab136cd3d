// The layout: a room type, a floor plan and a list of oriented 3D boxes.
//
// Frame: metres, +y up, floor plan in the x-z plane. Object positions are relative to
// FloorPlan::centroid (exactly ATISS's `translations` = box centre - floor centroid), and
// floor polygons are stored in the same centred frame. An object's local frame has its
// front along +z (3D-FUTURE convention); yaw rotates it about +y, so the front points to
// (sin yaw, cos yaw) in (x, z). half_size is the half extent along local x, y, z.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace cofs {

struct Vec2 {
  double x = 0.0;
  double z = 0.0;
};

struct Vec3 {
  float x = 0.0f;
  float y = 0.0f;
  float z = 0.0f;
};

struct Object {
  std::string label;  // class name from the room type's object_types, e.g. "double_bed"
  Vec3 position;      // box centre relative to the floor centroid, metres
  Vec3 half_size;     // half extents along the local axes, metres, > 0
  float yaw = 0.0f;   // rotation about +y, radians, in [-pi, pi]
};

// The 7 continuous attributes of an object, in token order after the class token.
enum Attr : int { kTx = 0, kTy, kTz, kSx, kSy, kSz, kYaw, kNumAttrs };
using AttrValues = std::array<float, kNumAttrs>;
const char* attr_name(int attr);   // short name: "tx", ..., "yaw" ("?" out of range)
const char* attr_field(int attr);  // scene-JSON field: "position.x", ..., "yaw"
AttrValues attr_values(const Object& o);
void set_attr_values(Object& o, const AttrValues& v);

// One simple polygon of the floor: an open ring, counter-clockwise in (x, z) (positive
// shoelace area), with optional holes (clockwise).
struct Polygon {
  std::vector<Vec2> outer;
  std::vector<std::vector<Vec2>> holes;
};

struct Bounds2 {
  double min_x = 0, min_z = 0, max_x = 0, max_z = 0;
  double width() const { return max_x - min_x; }
  double depth() const { return max_z - min_z; }
};

struct FloorPlan {
  std::vector<Polygon> polygons;  // centred frame (same as Object::position)
  Vec3 centroid;                  // world position of the centred frame's origin

  bool empty() const { return polygons.empty(); }
  double area() const;
  Bounds2 bounds() const;
  bool contains(Vec2 p) const;  // inside or on the boundary

  // A single polygon from its corner points (either orientation) in the centred frame.
  // Throws InputError for fewer than 3 points, non-finite values, zero area or a
  // self-intersecting ring.
  static FloorPlan from_points(const std::vector<Vec2>& points, Vec3 centroid = {});

  // The union of floor triangles as ATISS stores them: `vertices` (V, 3) in world
  // coordinates, `faces` (F, 3) indices, `centroid` subtracted from x and z. Throws
  // InputError for out-of-range indices, non-finite vertices or an empty union.
  static FloorPlan from_triangles(const std::vector<std::array<double, 3>>& vertices,
                                  const std::vector<std::array<int64_t, 3>>& faces, Vec3 centroid);

  // Triangulates the polygons (ear clipping; holes are bridged) into world-coordinate
  // vertices at y = centroid.y and triangle indices: the inverse of from_triangles.
  void to_triangles(std::vector<std::array<double, 3>>& vertices,
                    std::vector<std::array<int64_t, 3>>& faces) const;

  // The floor rotated by `angle` radians about +y around the centred origin.
  FloorPlan rotated(double angle) const;
};

struct Layout {
  std::string room_type;  // "bedroom", ...
  std::string scene_id;   // e.g. ATISS "MasterBedroom-28057"; may be empty
  FloorPlan floor;
  std::vector<Object> objects;
};

// Checks values a layout must have wherever it came from: finite numbers, positive
// sizes, non-empty labels; throws InputError naming the object index and field.
void validate_layout(const Layout& layout);

// Wraps an angle into [-pi, pi].
float wrap_angle(float a);

}  // namespace cofs
