// A Wavefront OBJ model (a 3D-FUTURE raw_model.obj) loaded as one indexed triangle mesh
// for glTF: what the furniture export needs of it and nothing more.
//
// Read with Debian's tinyobjloader (float build), faces triangulated. Each distinct
// (vertex, normal, texture coordinate) triple of a face corner becomes one vertex. A
// corner without a normal gets its triangle's flat normal. Texture coordinates are
// flipped to glTF's convention (v = 1 - v_obj: OBJ's origin is the bottom-left corner,
// glTF's the top-left one). All shapes and materials are merged into one primitive.
//
// Texture: the first material's map_Kd (model.mtl, relative to the OBJ's folder) if it
// names an existing PNG or JPEG file, else texture.png beside the OBJ, as 3D-FUTURE ships
// it (the folder's image.jpg is a preview render of the model, not a texture). A mesh
// without texture coordinates has no texture.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace cofs {

struct ObjMesh {
  std::vector<float> positions;       // (V, 3), model coordinates
  std::vector<float> normals;         // (V, 3), unit length
  std::vector<float> uvs;             // (V, 2), glTF convention; empty: no texture coordinates
  std::vector<uint32_t> indices;      // (F * 3), counter-clockwise as in the OBJ
  std::filesystem::path texture;      // PNG or JPEG; empty: none
  std::array<float, 3> min{}, max{};  // bounds of `positions` (the referenced vertices)
};

// Throws InputError naming the file when it is missing, malformed, or has no triangle.
ObjMesh load_obj_mesh(const std::filesystem::path& obj);

}  // namespace cofs
