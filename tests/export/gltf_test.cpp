// glTF export: the .glb loads back with tinygltf; node and material counts, node names,
// extras, the vertices of a box against footprint() and its vertical extent, outward
// face winding, the floor area, and no file left behind when writing fails.
#include <gtest/gtest.h>

#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include "core/error.h"
#include "export/gltf.h"
#include "layout/geometry.h"
#include "render/render.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;

Layout small_layout() {
  Layout l;
  l.room_type = "bedroom";
  l.scene_id = "Test-1";
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 1}, {0, 1}, {0, 2}, {-2, 2}},
                                   {10.0f, 0.0f, -4.0f});
  l.objects.push_back({"double_bed", {-0.8f, 0.45f, -1.0f}, {0.8f, 0.45f, 1.0f}, 0.0f});
  l.objects.push_back({"nightstand", {1.2f, 0.25f, -1.6f}, {0.25f, 0.25f, 0.2f}, 0.7f});
  l.objects.push_back({"nightstand", {1.5f, 0.25f, 0.0f}, {0.25f, 0.25f, 0.2f}, -2.0f});
  l.objects.push_back({"ceiling_lamp", {0.0f, 2.6f, 0.0f}, {0.3f, 0.1f, 0.3f}, 0.0f});
  return l;
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::path(COFS_BINARY_DIR) / "test-tmp" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

tinygltf::Model load(const fs::path& p) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromFile(&model, &err, &warn, p.string());
  EXPECT_TRUE(ok) << err << warn;
  EXPECT_TRUE(err.empty()) << err;
  return model;
}

std::vector<float> floats(const tinygltf::Model& m, int accessor) {
  const auto& acc = m.accessors.at(static_cast<size_t>(accessor));
  EXPECT_EQ(acc.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const auto& view = m.bufferViews.at(static_cast<size_t>(acc.bufferView));
  const auto& buf = m.buffers.at(static_cast<size_t>(view.buffer));
  std::vector<float> out(acc.count * 3);
  std::memcpy(out.data(), buf.data.data() + view.byteOffset + acc.byteOffset,
              out.size() * sizeof(float));
  return out;
}

std::vector<uint32_t> indices(const tinygltf::Model& m, int accessor) {
  const auto& acc = m.accessors.at(static_cast<size_t>(accessor));
  EXPECT_EQ(acc.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
  const auto& view = m.bufferViews.at(static_cast<size_t>(acc.bufferView));
  const auto& buf = m.buffers.at(static_cast<size_t>(view.buffer));
  std::vector<uint32_t> out(acc.count);
  std::memcpy(out.data(), buf.data.data() + view.byteOffset + acc.byteOffset,
              out.size() * sizeof(uint32_t));
  return out;
}

const tinygltf::Node& node_named(const tinygltf::Model& m, const std::string& name) {
  for (const auto& n : m.nodes) {
    if (n.name == name) return n;
  }
  ADD_FAILURE() << "no node " << name;
  return m.nodes.at(0);
}

TEST(Gltf, LoadsBackWithNodesMaterialsAndExtras) {
  const fs::path dir = temp_dir("gltf");
  const Layout l = small_layout();
  write_glb(l, dir / "a.glb");
  const tinygltf::Model m = load(dir / "a.glb");
  EXPECT_EQ(m.nodes.size(), l.objects.size() + 2);  // objects, floor, root
  EXPECT_EQ(m.materials.size(), 4u);                // floor + 3 classes
  EXPECT_EQ(m.meshes.size(), l.objects.size() + 1);
  ASSERT_EQ(m.scenes.size(), 1u);
  ASSERT_EQ(m.scenes[0].nodes.size(), 1u);
  const auto& root = m.nodes.at(static_cast<size_t>(m.scenes[0].nodes[0]));
  EXPECT_EQ(root.name, "Test-1");
  EXPECT_EQ(root.children.size(), l.objects.size() + 1);
  EXPECT_EQ(m.scenes[0].extras.Get("room_type").Get<std::string>(), "bedroom");
  EXPECT_EQ(m.scenes[0].extras.Get("floor_centroid").Get(0).GetNumberAsDouble(), 10.0);
  std::set<std::string> names;
  for (const auto& n : m.nodes) names.insert(n.name);
  for (const char* want :
       {"floor", "0_double_bed", "1_nightstand", "2_nightstand", "3_ceiling_lamp"}) {
    EXPECT_TRUE(names.count(want)) << want;
  }
  EXPECT_EQ(node_named(m, "2_nightstand").extras.Get("class").Get<std::string>(), "nightstand");
  // Material colour: the class colour, linearised.
  for (const auto& mat : m.materials) {
    if (mat.name != "double_bed") continue;
    const auto c = class_color("double_bed");
    const double lin = std::pow((c[2] / 255.0 + 0.055) / 1.055, 2.4);
    EXPECT_NEAR(mat.pbrMetallicRoughness.baseColorFactor[2], lin, 1e-9);
  }
  for (const auto& mat : m.materials) {
    if (mat.name == "ceiling_lamp") {
      EXPECT_EQ(mat.alphaMode, "BLEND");
    }
  }
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 1);
}

TEST(Gltf, BoxVerticesMatchTheFootprint) {
  const fs::path dir = temp_dir("gltf_box");
  const Layout l = small_layout();
  write_glb(l, dir / "a.glb");
  const tinygltf::Model m = load(dir / "a.glb");
  for (size_t i = 0; i < l.objects.size(); ++i) {
    const Object& o = l.objects[i];
    const auto& node = node_named(m, std::to_string(i) + "_" + o.label);
    ASSERT_GE(node.mesh, 0);
    const auto& prim = m.meshes.at(static_cast<size_t>(node.mesh)).primitives.at(0);
    const std::vector<float> pos = floats(m, prim.attributes.at("POSITION"));
    const std::vector<float> nrm = floats(m, prim.attributes.at("NORMAL"));
    const std::vector<uint32_t> idx = indices(m, prim.indices);
    ASSERT_EQ(pos.size(), 24u * 3u);
    ASSERT_EQ(idx.size(), 36u);
    // Every vertex is a footprint corner at the bottom or the top of the box.
    const Footprint f = footprint(o);
    for (size_t v = 0; v < 24; ++v) {
      const float x = pos[v * 3], y = pos[v * 3 + 1], z = pos[v * 3 + 2];
      EXPECT_TRUE(std::abs(y - (o.position.y - o.half_size.y)) < 1e-5 ||
                  std::abs(y - (o.position.y + o.half_size.y)) < 1e-5)
          << y;
      double best = 1e9;
      for (const auto& c : f) best = std::min(best, std::hypot(c.x - x, c.z - z));
      EXPECT_LT(best, 1e-5) << "vertex " << v << " of " << o.label;
    }
    // And every footprint corner is used.
    for (const auto& c : f) {
      bool found = false;
      for (size_t v = 0; v < 24 && !found; ++v)
        found = std::hypot(c.x - pos[v * 3], c.z - pos[v * 3 + 2]) < 1e-5;
      EXPECT_TRUE(found);
    }
    // Triangles wind counter-clockwise seen from outside: the geometric normal agrees
    // with the stored one and points away from the centre.
    for (size_t t = 0; t < 12; ++t) {
      const float* a = &pos[idx[t * 3] * 3];
      const float* b = &pos[idx[t * 3 + 1] * 3];
      const float* c = &pos[idx[t * 3 + 2] * 3];
      const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]},
                   w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
      const double n[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2],
                           u[0] * w[1] - u[1] * w[0]};
      const float* sn = &nrm[idx[t * 3] * 3];
      EXPECT_GT(n[0] * sn[0] + n[1] * sn[1] + n[2] * sn[2], 0.0);
      const double out[3] = {a[0] - o.position.x, a[1] - o.position.y, a[2] - o.position.z};
      EXPECT_GT(out[0] * sn[0] + out[1] * sn[1] + out[2] * sn[2], 0.0);
    }
  }
}

TEST(Gltf, FloorFacesUpAndCoversTheArea) {
  const Layout l = small_layout();
  const fs::path dir = temp_dir("gltf_floor");
  write_glb(l, dir / "a.glb");
  const tinygltf::Model m = load(dir / "a.glb");
  const auto& prim = m.meshes.at(static_cast<size_t>(node_named(m, "floor").mesh)).primitives.at(0);
  const std::vector<float> pos = floats(m, prim.attributes.at("POSITION"));
  const std::vector<uint32_t> idx = indices(m, prim.indices);
  double area = 0.0;
  for (size_t t = 0; t + 2 < idx.size(); t += 3) {
    const float* a = &pos[idx[t] * 3];
    const float* b = &pos[idx[t + 1] * 3];
    const float* c = &pos[idx[t + 2] * 3];
    EXPECT_EQ(a[1], 0.0f);
    // y of (b - a) x (c - a): positive = facing +y.
    const double ny = (b[2] - a[2]) * (c[0] - a[0]) - (b[0] - a[0]) * (c[2] - a[2]);
    EXPECT_GT(ny, 0.0);
    area += 0.5 * ny;
  }
  EXPECT_NEAR(area, l.floor.area(), 1e-5);
}

TEST(Gltf, BadLayoutAndFailedWritesLeaveNothing) {
  const fs::path dir = temp_dir("gltf_fail");
  std::ofstream(dir / "file.txt") << "x";
  EXPECT_ANY_THROW(write_glb(small_layout(), dir / "file.txt" / "a.glb"));
  Layout bad = small_layout();
  bad.objects[1].half_size.y = -1.0f;
  EXPECT_THROW(write_glb(bad, dir / "b.glb"), InputError);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 1);
}

TEST(Gltf, BytesStartWithTheGlbHeader) {
  const std::string b = glb_bytes(small_layout());
  ASSERT_GT(b.size(), 20u);
  EXPECT_EQ(b.substr(0, 4), "glTF");
  uint32_t version = 0, length = 0;
  std::memcpy(&version, b.data() + 4, 4);
  std::memcpy(&length, b.data() + 8, 4);
  EXPECT_EQ(version, 2u);
  EXPECT_EQ(length, b.size());
}

}  // namespace
}  // namespace cofs
