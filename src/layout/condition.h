// Condition files (`--condition C.json`): a partial layout in which any subset of each
// object's attributes is fixed, for attribute-level conditioning (docs/condition-json.md).
//
//   {"format": "cofs-condition", "version": 1,          (both optional)
//    "room_type": "bedroom",                            (optional; checked against the model)
//    "n_objects": 8,                                    (optional total number of objects)
//    "objects": [
//      {"class": "double_bed"},
//      {"class": "nightstand", "position": [1.2, null, -0.4]},
//      {"position": {"x": 0.5, "z": 1.0}, "size": {"x": 2.0}},
//      {"class": "wardrobe", "yaw": 3.1416}]}
// position: box centre in metres (relative to the floor centroid), any of x, y, z, as an
// object or a 3-array with nulls; size: full extents in metres, or half_size: half extents
// (not both); yaw: radians about +y (or yaw_deg: degrees).
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "layout/layout.h"

namespace cofs {

struct ObjectCondition {
  std::optional<std::string> label;
  // tx, ty, tz, half sizes x, y, z, yaw (token order); nullopt = free.
  std::array<std::optional<float>, kNumAttrs> values;

  bool empty() const;
  bool complete() const;                                // class and all 7 values fixed
  static ObjectCondition from_object(const Object& o);  // everything fixed
};

struct LayoutCondition {
  std::string room_type;  // empty = any
  int n_objects = 0;      // 0 = not given
  std::vector<ObjectCondition> objects;
};

// Parses and validates (types, finite numbers, positive sizes, size vs half_size, known
// class for the room type when given, n_objects >= objects); errors name the field.
LayoutCondition condition_from_json(std::string_view text, const std::string& where);
LayoutCondition read_condition_json(const std::filesystem::path& path);
std::string condition_to_json(const LayoutCondition& c);

}  // namespace cofs
