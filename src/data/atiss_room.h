// One ATISS room folder: boxes.npz (+ room_mask.png) <-> Layout.
//
// read: class names come from the dataset's class_labels (argmax of the one-hot row;
// "start"/"end" rows are rejected), the floor plan from floor_plan_vertices/faces minus
// floor_plan_centroid. write: the exact ATISS keys and dtypes (see shared notes), with
// room_layout rendered by our floor-mask rasteriser, and room_mask.png beside it.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "layout/layout.h"

namespace cofs {

struct AtissRoomInfo {
  std::string scene_id;                 // e.g. "MasterBedroom-28057"
  std::string scene_uid;                // json_path + "_" + scene_id
  std::string json_path;                // house JSON basename
  std::string scene_type;               // lower-cased room type
  std::vector<std::string> uids, jids;  // per object ("" when unknown)
  // write only, optional: the floor mesh to store as floor_plan_vertices / faces (world
  // coordinates) and floor_plan_centroid, as ATISS stores the raw Floor meshes of a
  // room. Empty / unset: the triangulated layout.floor and its centroid. room_layout
  // is rendered from layout.floor either way.
  std::vector<std::array<double, 3>> floor_vertices;
  std::vector<std::array<int64_t, 3>> floor_faces;
  std::optional<std::array<double, 3>> floor_centroid;
};

// `path` is the room folder or its boxes.npz. `class_labels` as in dataset_stats.
Layout read_atiss_room(const std::filesystem::path& path,
                       const std::vector<std::string>& class_labels, AtissRoomInfo* info = nullptr);

// Writes <room_dir>/boxes.npz and <room_dir>/room_mask.png. `room_side` sets the
// room_layout window (the room type's). Objects whose label is not in class_labels
// raise InputError. Each file is written atomically.
void write_atiss_room(const std::filesystem::path& room_dir, const Layout& layout,
                      const std::vector<std::string>& class_labels, float room_side,
                      const AtissRoomInfo& info);

}  // namespace cofs
