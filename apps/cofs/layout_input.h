// One layout from any input a user points the CLI at: a scene JSON (*.json), an ATISS
// room folder, or its boxes.npz. Shared by `cofs render` and `cofs export`.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "data/atiss_room.h"
#include "layout/layout.h"

namespace cofs::cli {

struct LayoutInput {
  Layout layout;
  bool atiss = false;                     // read from boxes.npz
  AtissRoomInfo info;                     // ATISS metadata (atiss only)
  std::vector<std::string> class_labels;  // the class list the room was read with
};

// ATISS class labels come from dataset_stats.txt in the room folder's parent if present,
// else from the built-in room type `room_type_name` (when not empty), else from the
// npz's scene_type. The layout's room_type is set to a built-in name when one is known
// (e.g. "masterbedroom" -> "bedroom"). Throws InputError naming the path.
LayoutInput read_layout_input(const std::string& path, const std::string& room_type_name);

// The built-in room type a free-form name refers to ("MasterBedroom" -> "bedroom"),
// or "" when none does.
std::string guess_room_type(const std::string& name);

// The lower-cased extension of a path, with its dot (".png"), or "".
std::string lower_extension(const std::filesystem::path& p);

}  // namespace cofs::cli
