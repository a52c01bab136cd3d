// Private to src/synth: the placement engine of the furnishing rules. It keeps the
// objects placed so far with their footprints and clearance zones (floor areas other
// groups must keep free: the space in front of a wardrobe, between a sofa and its TV,
// around a dining set) and accepts a new object or group only when every footprint lies
// inside the floor, overlaps no other footprint and no other group's zone.
#pragma once

#include <random>
#include <string>
#include <vector>

#include "core/constants.h"
#include "layout/geometry.h"
#include "layout/layout.h"
#include "layout/room_type.h"
#include "synth/catalog.h"
#include "synth/room_shape.h"

namespace cofs::synth {

// A local frame: origin and yaw; local (u, v) maps to origin + rotate_yaw((u, v), yaw),
// so on a wall frame u runs along the wall and v into the room.
struct Frame {
  Vec2 origin;
  double yaw = 0;
  Vec2 at(double u, double v) const {
    const Vec2 r = rotate_yaw({u, v}, yaw);
    return {origin.x + r.x, origin.z + r.z};
  }
};

// The frame on wall `w` at distance t from its start.
inline Frame wall_frame(const Wall& w, double t) {
  return {{w.a.x + w.dir.x * t, w.a.z + w.dir.z * t}, w.yaw};
}

struct Placed {
  Object obj;
  Footprint fp;
  bool ceiling = false;
  int group = -1;
  std::vector<Footprint> zones;
};

// An object to add with its zones (all in world coordinates).
struct Candidate {
  Object obj;
  std::vector<Footprint> zones;
};

class Furnisher {
 public:
  Furnisher(const RoomType& rt, const RoomShape& shape, std::mt19937_64& rng);

  const RoomShape& shape() const { return shape_; }
  std::mt19937_64& rng() { return rng_; }
  double ceiling_height() const { return ceiling_; }
  const std::vector<Placed>& placed() const { return placed_; }
  int count() const { return static_cast<int>(placed_.size()); }
  int slots_left() const { return max_objects_ - count(); }
  int new_group() { return next_group_++; }
  bool has(const std::string& label) const;

  // An object standing on the floor (position.y = half.y) at `c` with `yaw`.
  static Object make(const std::string& label, Vec3 half, Vec2 c, double yaw);
  // The zone of depth `depth` in front of an object (same width).
  static Footprint front_zone(const Object& o, double depth);

  bool fits(const Candidate& c, int group) const;
  // All or nothing: adds every candidate of the group, or none. Candidates of the same
  // group may sit in each other's zones but must not overlap each other.
  bool try_add(const std::vector<Candidate>& group_members, int group);
  bool try_add(const Candidate& c, int group) { return try_add(std::vector<Candidate>{c}, group); }

  // An object with its back against a random wall, facing into the room, with a front
  // clearance of `clear` metres. `corner` = probability of pushing it into a corner.
  // Returns the index of the placed object or -1.
  int place_on_wall(const std::string& label, Vec3 half, double clear, double corner,
                    int tries = 40);
  // A lamp hanging from the ceiling centred at `c` (skipped when outside the floor).
  int place_lamp(const std::string& label, Vec2 c);

  Layout take_layout(const RoomType& rt, const std::string& scene_id);

 private:
  const RoomShape& shape_;
  std::mt19937_64& rng_;
  std::vector<Placed> placed_;
  int next_group_ = 0;
  int max_objects_;
  double ceiling_;
};

}  // namespace cofs::synth
