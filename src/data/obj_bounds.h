// The axis-aligned bounds of a Wavefront OBJ model's vertices: all a 3D-FUTURE model
// contributes to an ATISS box (ATISS takes trimesh's bounding box of raw_model.obj).
//
// Only "v x y z [w]" records are read (texture coordinates, normals, faces, groups and
// materials are skipped); every vertex counts, referenced by a face or not (assumption:
// 3D-FUTURE's raw models carry no stray vertices, so this equals trimesh's bounds).
#pragma once

#include <array>
#include <filesystem>
#include <string>
#include <string_view>

namespace cofs {

struct ObjBounds {
  std::array<double, 3> min{};
  std::array<double, 3> max{};
};

// Throws InputError "<where>: line N: ..." for a malformed or non-finite vertex, or
// "<where>: no vertices".
ObjBounds parse_obj_bounds(std::string_view text, const std::string& where);
// Reads the file; a missing or unreadable file is an InputError naming it.
ObjBounds read_obj_bounds(const std::filesystem::path& path);

}  // namespace cofs
