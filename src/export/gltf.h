// glTF 2.0 binary (.glb) export of a layout: the floor as a mesh and one box mesh per
// object (its oriented bounding box), one material per class (class_color), node names
// "<index>_<class>". Written with tinygltf, atomically.
//
// Frame: glTF is right-handed, +y up, metres: the same as ours, so x, y, z map directly.
// Everything is in the layout's centred frame (object positions as stored, the floor at
// y = 0, i.e. FloorPlan::to_triangles minus the centroid); the world centroid is kept in
// the scene's extras ("floor_centroid"). Transforms are baked into the vertices (nodes
// carry none). Node tree: scene -> "layout" root (or the scene_id) -> "floor" and one
// node per object, in object order. Colours: baseColorFactor is linear RGB, so the sRGB
// class colours are linearised; ceiling objects are translucent (alphaMode BLEND).
#pragma once

#include <filesystem>
#include <string>

#include "layout/layout.h"

namespace cofs {

// The .glb bytes. Throws InputError for an invalid layout or a floor that cannot be
// triangulated.
std::string glb_bytes(const Layout& layout);
void write_glb(const Layout& layout, const std::filesystem::path& path);

}  // namespace cofs
