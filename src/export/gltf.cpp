// glTF binary export with tinygltf (Debian's compiled library: TINYGLTF_IMPLEMENTATION is
// not defined here). One buffer; per mesh a POSITION, a NORMAL and an index accessor.
// Boxes have 24 vertices (4 per face, so that each face has its own normal) and 12
// triangles, counter-clockwise seen from outside as glTF requires. Furniture meshes add
// TEXCOORD_0 and an embedded image; every buffer block is padded to 4 bytes.
#include "export/gltf.h"

#include <spdlog/spdlog.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "core/error.h"
#include "core/file_io.h"
#include "export/obj_mesh.h"
#include "layout/geometry.h"
#include "layout/room_type.h"
#include "render/render.h"

namespace cofs {

namespace {

struct MeshData {
  std::vector<float> positions;   // (V, 3)
  std::vector<float> normals;     // (V, 3)
  std::vector<uint32_t> indices;  // (F * 3)
  std::vector<float> uvs;         // (V, 2) or empty
};

double srgb_to_linear(uint8_t c) {
  const double v = c / 255.0;
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

class Builder {
 public:
  tinygltf::Model model;

  Builder() {
    model.asset.version = "2.0";
    model.asset.generator = "cofs";
    model.buffers.emplace_back();
  }

  int add_mesh(const std::string& name, const MeshData& m, int material) {
    tinygltf::Primitive prim;
    prim.attributes["POSITION"] = add_vec3(m.positions, /*with_bounds=*/true);
    prim.attributes["NORMAL"] = add_vec3(m.normals, /*with_bounds=*/false);
    if (!m.uvs.empty()) prim.attributes["TEXCOORD_0"] = add_vec2(m.uvs);
    prim.indices = add_indices(m.indices);
    prim.material = material;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    tinygltf::Mesh mesh;
    mesh.name = name;
    mesh.primitives.push_back(std::move(prim));
    model.meshes.push_back(std::move(mesh));
    return static_cast<int>(model.meshes.size()) - 1;
  }

  int add_material(const std::string& name, std::array<uint8_t, 3> srgb, double alpha,
                   bool double_sided) {
    tinygltf::Material mat;
    mat.name = name;
    mat.pbrMetallicRoughness.baseColorFactor = {srgb_to_linear(srgb[0]), srgb_to_linear(srgb[1]),
                                                srgb_to_linear(srgb[2]), alpha};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = 0.85;
    if (alpha < 1.0) mat.alphaMode = "BLEND";
    mat.doubleSided = double_sided;
    model.materials.push_back(std::move(mat));
    return static_cast<int>(model.materials.size()) - 1;
  }

  // A material whose base colour is an image embedded in the buffer (PNG or JPEG bytes).
  int add_textured_material(const std::string& name, const std::string& image_bytes,
                            const std::string& mime) {
    tinygltf::Image image;
    image.name = name;
    image.mimeType = mime;
    image.bufferView = add_view(image_bytes.data(), image_bytes.size(), 0);
    model.images.push_back(std::move(image));
    if (model.samplers.empty()) {
      tinygltf::Sampler sampler;  // repeat wrapping, linear filtering
      sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
      sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
      model.samplers.push_back(sampler);
    }
    tinygltf::Texture texture;
    texture.source = static_cast<int>(model.images.size()) - 1;
    texture.sampler = 0;
    model.textures.push_back(texture);
    tinygltf::Material mat;
    mat.name = name;
    mat.pbrMetallicRoughness.baseColorTexture.index = static_cast<int>(model.textures.size()) - 1;
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = 0.85;
    model.materials.push_back(std::move(mat));
    return static_cast<int>(model.materials.size()) - 1;
  }

 private:
  int add_view(const void* data, size_t bytes, int target) {
    auto& buf = model.buffers[0].data;
    const size_t offset = buf.size();  // every block is padded to 4 bytes: aligned
    buf.resize(offset + (bytes + 3) / 4 * 4, 0);
    std::memcpy(buf.data() + offset, data, bytes);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = offset;
    view.byteLength = bytes;
    view.target = target;
    model.bufferViews.push_back(view);
    return static_cast<int>(model.bufferViews.size()) - 1;
  }

  int add_vec3(const std::vector<float>& v, bool with_bounds) {
    tinygltf::Accessor acc;
    acc.bufferView = add_view(v.data(), v.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    acc.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    acc.type = TINYGLTF_TYPE_VEC3;
    acc.count = v.size() / 3;
    if (with_bounds) {  // required for POSITION
      acc.minValues.assign(3, std::numeric_limits<double>::max());
      acc.maxValues.assign(3, std::numeric_limits<double>::lowest());
      for (size_t i = 0; i < v.size(); ++i) {
        acc.minValues[i % 3] = std::min(acc.minValues[i % 3], static_cast<double>(v[i]));
        acc.maxValues[i % 3] = std::max(acc.maxValues[i % 3], static_cast<double>(v[i]));
      }
    }
    model.accessors.push_back(std::move(acc));
    return static_cast<int>(model.accessors.size()) - 1;
  }

  int add_vec2(const std::vector<float>& v) {
    tinygltf::Accessor acc;
    acc.bufferView = add_view(v.data(), v.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    acc.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    acc.type = TINYGLTF_TYPE_VEC2;
    acc.count = v.size() / 2;
    model.accessors.push_back(std::move(acc));
    return static_cast<int>(model.accessors.size()) - 1;
  }

  int add_indices(const std::vector<uint32_t>& idx) {
    tinygltf::Accessor acc;
    acc.bufferView =
        add_view(idx.data(), idx.size() * sizeof(uint32_t), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    acc.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    acc.type = TINYGLTF_TYPE_SCALAR;
    acc.count = idx.size();
    model.accessors.push_back(std::move(acc));
    return static_cast<int>(model.accessors.size()) - 1;
  }
};

// The floor in the centred frame at y = 0, facing +y.
MeshData floor_mesh(const FloorPlan& floor) {
  std::vector<std::array<double, 3>> vertices;
  std::vector<std::array<int64_t, 3>> faces;
  floor.to_triangles(vertices, faces);
  MeshData m;
  for (const auto& v : vertices) {
    m.positions.push_back(static_cast<float>(v[0] - floor.centroid.x));
    m.positions.push_back(0.0f);
    m.positions.push_back(static_cast<float>(v[2] - floor.centroid.z));
    m.normals.insert(m.normals.end(), {0.0f, 1.0f, 0.0f});
  }
  for (const auto& f : faces) {
    // to_triangles gives counter-clockwise triangles in (x, z), which face -y in a
    // right-handed frame: swap two corners so that the floor faces up.
    m.indices.push_back(static_cast<uint32_t>(f[0]));
    m.indices.push_back(static_cast<uint32_t>(f[2]));
    m.indices.push_back(static_cast<uint32_t>(f[1]));
  }
  return m;
}

// The oriented box of an object: local corners scaled by half_size, turned by yaw about
// +y (rotate_yaw, the same rotation as footprint()), moved to the position.
MeshData box_mesh(const Object& o) {
  struct V3 {
    double x, y, z;
  };
  // Per face: outward normal n and two axes u, v with u x v = n.
  const V3 faces[6][3] = {
      {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {{-1, 0, 0}, {0, 0, 1}, {0, 1, 0}},
      {{0, 1, 0}, {0, 0, 1}, {1, 0, 0}}, {{0, -1, 0}, {1, 0, 0}, {0, 0, 1}},
      {{0, 0, 1}, {1, 0, 0}, {0, 1, 0}}, {{0, 0, -1}, {0, 1, 0}, {1, 0, 0}},
  };
  const double h[3] = {o.half_size.x, o.half_size.y, o.half_size.z};
  MeshData m;
  for (uint32_t f = 0; f < 6; ++f) {
    const V3 n = faces[f][0], u = faces[f][1], v = faces[f][2];
    const double su[4] = {-1, 1, 1, -1}, sv[4] = {-1, -1, 1, 1};
    for (int k = 0; k < 4; ++k) {
      const V3 local = {(n.x + su[k] * u.x + sv[k] * v.x) * h[0],
                        (n.y + su[k] * u.y + sv[k] * v.y) * h[1],
                        (n.z + su[k] * u.z + sv[k] * v.z) * h[2]};
      const Vec2 r = rotate_yaw({local.x, local.z}, o.yaw);
      m.positions.push_back(static_cast<float>(o.position.x + r.x));
      m.positions.push_back(static_cast<float>(o.position.y + local.y));
      m.positions.push_back(static_cast<float>(o.position.z + r.z));
      const Vec2 rn = rotate_yaw({n.x, n.z}, o.yaw);
      m.normals.push_back(static_cast<float>(rn.x));
      m.normals.push_back(static_cast<float>(n.y));
      m.normals.push_back(static_cast<float>(rn.z));
    }
    const uint32_t b = 4 * f;
    m.indices.insert(m.indices.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
  }
  return m;
}

// A retrieved model as a glTF mesh, centred on its vertex bounds.
struct FurnitureMesh {
  int mesh = -1;
  std::array<double, 3> half{};  // half extents of the mesh's bounds
  bool textured = false;
};

std::string image_mime(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" ? "image/png" : "image/jpeg";
}

// Loads the model's OBJ into the builder; nullopt (and a warning) when it cannot be read.
std::optional<FurnitureMesh> add_furniture_mesh(Builder& b, const FurnitureModel& model,
                                                int class_material) {
  ObjMesh obj;
  try {
    obj = load_obj_mesh(model.obj);
  } catch (const InputError& e) {
    spdlog::warn("glTF: model {} stays a box: {}", model.model_id, e.what());
    return std::nullopt;
  }
  FurnitureMesh fm;
  MeshData m;
  m.positions.resize(obj.positions.size());
  for (size_t i = 0; i < obj.positions.size(); ++i) {
    const size_t k = i % 3;
    m.positions[i] = obj.positions[i] - 0.5f * (obj.min[k] + obj.max[k]);
  }
  for (int k = 0; k < 3; ++k) fm.half[k] = 0.5 * (static_cast<double>(obj.max[k]) - obj.min[k]);
  m.normals = std::move(obj.normals);
  m.indices = std::move(obj.indices);
  int material = class_material;
  if (!obj.texture.empty() && !obj.uvs.empty()) {
    try {
      material =
          b.add_textured_material(model.model_id, read_file(obj.texture), image_mime(obj.texture));
      m.uvs = std::move(obj.uvs);
      fm.textured = true;
    } catch (const InputError& e) {
      spdlog::warn("glTF: model {} without its texture: {}", model.model_id, e.what());
    }
  }
  fm.mesh = b.add_mesh(model.model_id, m, material);
  return fm;
}

tinygltf::Model build_model(const Layout& layout, const GlbOptions& opts, GlbSummary& summary) {
  validate_layout(layout);
  Builder b;
  tinygltf::Node root;
  root.name = layout.scene_id.empty() ? "layout" : layout.scene_id;

  const MeshData floor = floor_mesh(layout.floor);
  std::vector<int> children;
  if (!floor.indices.empty()) {
    const int mat = b.add_material("floor", {234, 227, 214}, 1.0, /*double_sided=*/true);
    tinygltf::Node node;
    node.name = "floor";
    node.mesh = b.add_mesh("floor", floor, mat);
    b.model.nodes.push_back(std::move(node));
    children.push_back(static_cast<int>(b.model.nodes.size()) - 1);
  }
  std::map<std::string, int> materials;  // class -> material index
  // model id -> its mesh (nullopt: the model failed to load)
  std::map<std::string, std::optional<FurnitureMesh>> furniture;
  for (size_t i = 0; i < layout.objects.size(); ++i) {
    const Object& o = layout.objects[i];
    auto it = materials.find(o.label);
    if (it == materials.end()) {
      const bool ceiling = is_ceiling_object(o.label);
      it = materials
               .emplace(o.label,
                        b.add_material(o.label, class_color(o.label), ceiling ? 0.55 : 1.0, false))
               .first;
    }
    const FurnitureModel* model =
        opts.furniture ? opts.furniture->closest(layout.room_type, o.label, o.half_size) : nullptr;
    const FurnitureMesh* fm = nullptr;
    if (model != nullptr) {
      auto f = furniture.find(model->model_id);
      if (f == furniture.end()) {
        f = furniture.emplace(model->model_id, add_furniture_mesh(b, *model, it->second)).first;
        if (f->second) {
          ++summary.models;
          if (f->second->textured) ++summary.textured;
        }
      }
      if (f->second) fm = &*f->second;
    }
    tinygltf::Node node;
    node.name = std::to_string(i) + "_" + o.label;
    tinygltf::Value::Object extras;
    extras["class"] = tinygltf::Value(o.label);
    extras["index"] = tinygltf::Value(static_cast<int>(i));
    if (fm != nullptr) {
      node.mesh = fm->mesh;
      node.translation = {o.position.x, o.position.y, o.position.z};
      node.rotation = {0.0, std::sin(0.5 * o.yaw), 0.0, std::cos(0.5 * o.yaw)};  // x, y, z, w
      if (opts.fit == FurnitureFit::box) {
        const double h[3] = {o.half_size.x, o.half_size.y, o.half_size.z};
        node.scale.resize(3);
        for (int k = 0; k < 3; ++k) node.scale[k] = fm->half[k] > 1e-9 ? h[k] / fm->half[k] : 1.0;
      }
      extras["model_id"] = tinygltf::Value(model->model_id);
      ++summary.furnished;
    } else {
      node.mesh = b.add_mesh(node.name, box_mesh(o), it->second);
      ++summary.boxes;
      if (opts.furniture != nullptr) ++summary.boxes_by_class[o.label];
    }
    node.extras = tinygltf::Value(std::move(extras));
    b.model.nodes.push_back(std::move(node));
    children.push_back(static_cast<int>(b.model.nodes.size()) - 1);
  }
  root.children = children;
  tinygltf::Scene scene;
  scene.name = root.name;
  b.model.nodes.push_back(std::move(root));

  scene.nodes.push_back(static_cast<int>(b.model.nodes.size()) - 1);
  tinygltf::Value::Object extras;
  extras["room_type"] = tinygltf::Value(layout.room_type);
  extras["scene_id"] = tinygltf::Value(layout.scene_id);
  extras["units"] = tinygltf::Value(std::string("m"));
  extras["floor_centroid"] = tinygltf::Value(
      tinygltf::Value::Array{tinygltf::Value(static_cast<double>(layout.floor.centroid.x)),
                             tinygltf::Value(static_cast<double>(layout.floor.centroid.y)),
                             tinygltf::Value(static_cast<double>(layout.floor.centroid.z))});
  scene.extras = tinygltf::Value(std::move(extras));
  b.model.scenes.push_back(std::move(scene));
  b.model.defaultScene = 0;
  return std::move(b.model);
}

}  // namespace

std::string glb_bytes(const Layout& layout, const GlbOptions& options, GlbSummary* summary) {
  GlbSummary local;
  const tinygltf::Model model = build_model(layout, options, summary ? *summary : local);
  tinygltf::TinyGLTF gltf;
  std::ostringstream out(std::ios::binary);
  if (!gltf.WriteGltfSceneToStream(&model, out, /*prettyPrint=*/false, /*writeBinary=*/true)) {
    throw std::runtime_error("glTF: tinygltf could not serialise the model");
  }
  return std::move(out).str();
}

void write_glb(const Layout& layout, const std::filesystem::path& path, const GlbOptions& options,
               GlbSummary* summary) {
  write_file_atomic(path, glb_bytes(layout, options, summary));
}

}  // namespace cofs
