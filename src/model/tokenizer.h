// Layout <-> model tokens (torch-free). A room of k objects becomes k class ids and
// k x 7 normalised values (token order: class, tx, ty, tz, sx, sy, sz, yaw), and a floor
// mask; the inverse maps sampled tokens back to objects in metres and radians.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "data/dataset_stats.h"
#include "layout/layout.h"

namespace cofs {

struct RoomTokens {
  std::vector<int64_t> cls;  // (k) class ids
  std::vector<float> val;    // (k * 7) values in [-1, 1]
  std::vector<float> floor;  // (m * m) floor mask in [0, 1]
  int n_objects() const { return static_cast<int>(cls.size()); }
};

struct Tokenizer {
  std::vector<std::string> object_types;
  AttrBounds bounds;
  float room_side = 3.1f;
  int mask_size = 64;

  int class_id(const std::string& label) const;  // throws InputError for unknown labels
  // The room rotated by `rotation` radians about +y, objects in `order` (indices into
  // room.objects; empty = as stored). Values are clipped to the bounds.
  RoomTokens encode(const Layout& room, double rotation, const std::vector<int>& order) const;
  // Floor mask only (m * m).
  std::vector<float> encode_floor(const FloorPlan& floor) const;
  // One object from a class id and 7 normalised values.
  Object decode_object(int64_t cls, const float* val) const;
  // ModelConfig::occupancy_frame of this tokenizer: lo, hi of tx, tz, sx, sz, yaw, then
  // room_side.
  std::vector<double> occupancy_frame() const;
};

// Bounds that keep every augmented rotation of the dataset inside [-1, 1], yaw in
// [-pi, pi]. quarter_turns_only: rotations by multiples of 90 degrees (x and z bounds
// become one symmetric interval); otherwise any angle (they are widened to the largest
// radius of the bounds box).
AttrBounds rotation_safe_bounds(const AttrBounds& b, bool quarter_turns_only = false);

}  // namespace cofs
