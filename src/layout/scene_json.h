// Scene JSON: the documented interchange format of one layout (docs/scene-json.md).
//
//   {"format": "cofs-scene", "version": 1, "units": "m", "up": "+y",
//    "room_type": "bedroom", "scene_id": "...",
//    "floor": {"polygons": [[[x, z], ...], ...], "centroid": [x, y, z],
//              "holes": [[ring, ...] per polygon]   (optional)},
//    "objects": [{"class": "double_bed", "position": [x, y, z],
//                 "half_size": [x, y, z], "yaw": 0.0}, ...]}
// Positions are relative to the floor centroid (the ATISS convention); yaw in radians.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "layout/layout.h"

namespace cofs {

std::string scene_to_json(const Layout& layout, int indent = 2);
// Parses and validates (finite numbers, positive sizes, a simple floor polygon, known
// room type and classes); `where` (a path) prefixes every InputError.
Layout scene_from_json(std::string_view text, const std::string& where);
Layout read_scene_json(const std::filesystem::path& path);
void write_scene_json(const std::filesystem::path& path, const Layout& layout);  // atomic

}  // namespace cofs
