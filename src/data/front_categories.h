// What ATISS's preprocessing keeps of a raw 3D-FRONT room, per room type: the mapping
// from 3D-FUTURE model categories to the room type's classes, and the filter parameters.
//
// Both are data taken from the public ATISS code (nv-tlabs/ATISS):
// scene_synthesis/datasets/base.py (THREED_FRONT_{BEDROOM,LIVINGROOM,LIBRARY}_FURNITURE;
// dining rooms use the living-room table) and scene_synthesis/datasets/__init__.py
// (filter_function). The tables are embedded (front_categories.cpp), one row per
// category, so the importer needs no data file at run time. Category names are
// 3D-FUTURE's model_info.json "category", lower-cased with " / " -> "/"
// (normalize_front_category).
#pragma once

#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace cofs {

struct FrontRoomFilter {
  std::string room_type;       // our name: "bedroom", "livingroom", "diningroom", "library"
  std::string type_substring;  // kept if the lower-cased 3D-FRONT room type contains it
  int min_objects = 3;         // at_least_boxes
  int max_objects = -1;        // at_most_boxes; -1: no limit (library)
  double max_extent = 6.0;     // floor_plan_with_limits, per axis x and z, metres
  std::vector<std::string> needs_one_of;          // contains_object_types ({} = no requirement)
  std::map<std::string, std::string> categories;  // normalised category -> class
};

// The filter of a room type (accepts the names room_type() accepts); throws InputError.
const FrontRoomFilter& front_room_filter(std::string_view room_type_name);

// 3D-FUTURE category -> the spelling the mapping tables use: lower-cased, " / " -> "/".
std::string normalize_front_category(std::string_view raw);

// Thresholds shared by all room types (ATISS utils.py / __init__.py).
inline constexpr double kFrontMinScale = 1e-5;     // any scale component below: room dropped
inline constexpr double kFrontMaxScale = 5.0;      // any scale component above: room dropped
inline constexpr double kFrontMaxTop = 4.0;        // furniture bbox max y above: room dropped
inline constexpr double kFrontMinBottom = -0.005;  // furniture bbox min y below: dropped

}  // namespace cofs
