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
//
// With a furniture catalogue (furniture.h), each object whose class has a 3D-FUTURE model
// is drawn as the retrieved model instead of its box: one glTF mesh per distinct model,
// stored centred on its vertex bounds, and instanced by the objects' nodes, which carry
// the transform T * R * S (translation = the box centre, R = the yaw about +y, the same
// rotation as rotate_yaw; S = the per-axis fit to the box, or 1: FurnitureFit). A
// textured model embeds its PNG / JPEG in the buffer (baseColorTexture, TEXCOORD_0);
// an untextured one takes its class material. An object without a model of its class,
// or whose model cannot be loaded (a warning), stays a box; node extras name the model.
#pragma once

#include <filesystem>
#include <map>
#include <string>

#include "export/furniture.h"
#include "layout/layout.h"

namespace cofs {

struct GlbOptions {
  FurnitureCatalog* furniture = nullptr;  // null: boxes only
  FurnitureFit fit = FurnitureFit::box;
};

struct GlbSummary {
  size_t furnished = 0;  // objects drawn as a model
  size_t boxes = 0;      // objects drawn as a box (no model, or a model that failed to load)
  size_t models = 0;     // distinct models (glTF meshes of furniture)
  size_t textured = 0;   // of those, with a texture
  std::map<std::string, size_t> boxes_by_class;  // with a catalogue: why boxes remained
};

// The .glb bytes; the counts are added to *summary. Throws InputError for an invalid
// layout or a floor that cannot be triangulated.
std::string glb_bytes(const Layout& layout, const GlbOptions& options = {},
                      GlbSummary* summary = nullptr);
void write_glb(const Layout& layout, const std::filesystem::path& path,
               const GlbOptions& options = {}, GlbSummary* summary = nullptr);

}  // namespace cofs
