// Furniture in exported scenes: the 3D-FUTURE catalogue of the fixture (tests/fixtures/
// 3dfront/future, written by make_3dfront_fixture.py), ATISS's closest-size retrieval, the
// bounds cache, the OBJ mesh loader, and GLBs whose objects are the retrieved meshes (read
// back with tinygltf: mesh / node / image counts, instancing, and every vertex, after its
// node's transform, inside its object's box), with boxes where a class has no model.
#include <gtest/gtest.h>

#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>

#include "core/error.h"
#include "export/furniture.h"
#include "export/gltf.h"
#include "export/obj_mesh.h"
#include "layout/geometry.h"
#include "test_util.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;

const fs::path kFuture = fs::path(COFS_FIXTURES) / "3dfront" / "future";

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::path(COFS_BINARY_DIR) / "test-tmp" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_text(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

using test::expect_input_error;

FurnitureCatalogOptions fixture_options(const fs::path& cache = {}) {
  FurnitureCatalogOptions o;
  o.future_dir = kFuture;
  o.cache = cache;
  return o;
}

std::string id_of(const FurnitureModel* m) {
  return m ? m->model_id : "(none)";
}

TEST(Furniture, IndexesTheRoomTypesModels) {
  FurnitureCatalog cat(fixture_options());
  const FurnitureIndexSummary& s = cat.index("bedroom");
  // m-bed, m-night, m-black, m-wardrobe, m-tall, m-lamp, m-chair, m-sofa, m-desk, m-desk-big;
  // m-tea's "tea table" is no bedroom class, m-nocat has no category, m-missing no folder.
  EXPECT_EQ(s.models, 10u);
  EXPECT_EQ(s.missing, 1u);
  EXPECT_EQ(s.unreadable, 0u);
  EXPECT_EQ(s.read, 10u);
  const auto& wardrobes = cat.models("bedroom", "wardrobe");
  ASSERT_EQ(wardrobes.size(), 2u);
  EXPECT_EQ(wardrobes[0].model_id, "m-tall");  // model id order
  EXPECT_EQ(wardrobes[1].model_id, "m-wardrobe");
  // Half extents of the bounds (-0.5, 0, -0.3)..(0.7, 2.2, 0.3).
  EXPECT_NEAR(wardrobes[1].half[0], 0.6, 1e-9);
  EXPECT_NEAR(wardrobes[1].half[1], 1.1, 1e-9);
  EXPECT_NEAR(wardrobes[1].half[2], 0.3, 1e-9);
  EXPECT_EQ(wardrobes[1].obj, kFuture / "m-wardrobe" / "raw_model.obj");
  // Living rooms map the same categories to their own classes.
  EXPECT_EQ(id_of(cat.closest("livingroom", "multi_seat_sofa", {1, 0.4f, 0.45f})), "m-sofa");
  EXPECT_EQ(id_of(cat.closest("diningroom", "lounge_chair", {0.3f, 0.45f, 0.3f})), "m-chair");
  EXPECT_TRUE(cat.models("livingroom", "double_bed").empty());
  expect_input_error([&] { cat.index("kitchen"); }, "kitchen");
}

TEST(Furniture, RetrievesTheModelClosestInSize) {
  FurnitureCatalog cat(fixture_options());
  // Wardrobes: m-wardrobe half (0.6, 1.1, 0.3), m-tall (0.5, 2.5, 0.3).
  EXPECT_EQ(id_of(cat.closest("bedroom", "wardrobe", {0.6f, 1.1f, 0.3f})), "m-wardrobe");
  EXPECT_EQ(id_of(cat.closest("bedroom", "wardrobe", {0.5f, 1.9f, 0.3f})), "m-tall");
  // Desks: m-desk (0.6, 0.375, 0.3), m-desk-big (0.9, 0.4, 0.4).
  EXPECT_EQ(id_of(cat.closest("bedroom", "desk", {0.55f, 0.38f, 0.3f})), "m-desk");
  EXPECT_EQ(id_of(cat.closest("bedroom", "desk", {0.8f, 0.4f, 0.35f})), "m-desk-big");
  // Sum of squares, not of absolute differences: for q = (0.69, 0.3875, 0.6), m-desk is
  // (0.09, 0.0125, 0.3) away (L1 0.4025, squares 0.0983), m-desk-big (0.21, 0.0125, 0.2)
  // (L1 0.4225, squares 0.0843): L1 would pick m-desk, ATISS's criterion m-desk-big.
  EXPECT_EQ(id_of(cat.closest("bedroom", "desk", {0.6f, 0.375f, 0.52f})), "m-desk");
  EXPECT_EQ(id_of(cat.closest("bedroom", "desk", {0.69f, 0.3875f, 0.6f})), "m-desk-big");
  // m-night and m-black are the same size: the first in model id order wins the tie.
  EXPECT_EQ(id_of(cat.closest("bedroom", "nightstand", {0.25f, 0.25f, 0.2f})), "m-black");
  EXPECT_EQ(id_of(cat.closest("bedroom", "double_bed", {0.1f, 0.1f, 0.1f})), "m-bed");
  // No model of the class.
  EXPECT_EQ(cat.closest("bedroom", "kids_bed", {1, 0.3f, 1}), nullptr);
  EXPECT_EQ(cat.closest("bedroom", "no_such_class", {1, 1, 1}), nullptr);
}

TEST(Furniture, CachesBoundsOutsideTheFutureFolder) {
  const fs::path dir = temp_dir("furniture-cache");
  const fs::path cache = dir / "sub" / "bounds.tsv";
  {
    FurnitureCatalog cat(fixture_options(cache));
    const auto s = cat.index("bedroom");
    EXPECT_EQ(s.read, 10u);
    EXPECT_EQ(s.cached, 0u);
  }
  ASSERT_TRUE(fs::is_regular_file(cache));
  {
    FurnitureCatalog cat(fixture_options(cache));
    const auto s = cat.index("bedroom");
    EXPECT_EQ(s.read, 0u);
    EXPECT_EQ(s.cached, 10u);
    EXPECT_EQ(id_of(cat.closest("bedroom", "wardrobe", {0.5f, 1.9f, 0.3f})), "m-tall");
    EXPECT_NEAR(cat.models("bedroom", "desk").at(0).half[1], 0.375, 1e-12);
  }
  // Refused inside the 3D-FUTURE folder, even through "..".
  expect_input_error([&] { FurnitureCatalog c(fixture_options(kFuture / "cache.tsv")); },
                     "may not be written inside the 3D-FUTURE folder");
  expect_input_error(
      [&] { FurnitureCatalog c(fixture_options(kFuture / "m-bed" / ".." / "x.tsv")); },
      "inside the 3D-FUTURE folder");
  EXPECT_FALSE(fs::exists(kFuture / "cache.tsv"));
}

TEST(Furniture, BadPathsAreInputErrorsNamingThem) {
  const fs::path dir = temp_dir("furniture-bad");
  FurnitureCatalogOptions o;
  o.future_dir = dir / "nope";
  expect_input_error([&] { FurnitureCatalog c(o); }, (dir / "nope").string() + ": not a folder");
  o.future_dir = dir;  // a folder without model_info.json
  expect_input_error([&] { FurnitureCatalog c(o); }, (dir / "model_info.json").string());
  write_text(dir / "bad.json", "[{\"model_id\": ");
  o.model_info = dir / "bad.json";
  expect_input_error([&] { FurnitureCatalog c(o); },
                     (dir / "bad.json").string() + ": malformed JSON");
  expect_input_error([] { furniture_fit("stretch"); }, "unknown furniture fit 'stretch'");
  EXPECT_EQ(furniture_fit("model"), FurnitureFit::model);
  expect_input_error([&] { load_obj_mesh(dir / "none.obj"); },
                     (dir / "none.obj").string() + ": missing");
}

TEST(Furniture, LoadsObjMeshesWithTexturesAndNormals) {
  const ObjMesh desk = load_obj_mesh(kFuture / "m-desk" / "raw_model.obj");
  EXPECT_EQ(desk.indices.size(), 36u);                          // 12 triangles
  EXPECT_EQ(desk.texture, kFuture / "m-desk" / "texture.png");  // model.mtl's map_Kd
  ASSERT_EQ(desk.uvs.size() / 2, desk.positions.size() / 3);
  EXPECT_EQ(desk.normals.size(), desk.positions.size());
  EXPECT_FLOAT_EQ(desk.min[0], -0.6f);
  EXPECT_FLOAT_EQ(desk.max[1], 0.75f);
  // No normals in the file: flat normals of the triangles, pointing out of the box.
  for (size_t t = 0; t < desk.indices.size(); t += 3) {
    const uint32_t v = desk.indices[t];
    float out = 0.0f;
    for (int k = 0; k < 3; ++k) {
      const float centre = 0.5f * (desk.min[k] + desk.max[k]);
      out += desk.normals[3 * v + k] * (desk.positions[3 * v + k] - centre);
    }
    EXPECT_GT(out, 0.0f) << "triangle " << t / 3;
  }
  // OBJ v = 1 at the top becomes glTF v = 0.
  std::set<float> vs;
  for (size_t i = 1; i < desk.uvs.size(); i += 2) vs.insert(desk.uvs[i]);
  EXPECT_EQ(vs, (std::set<float>{0.0f, 1.0f}));

  const ObjMesh big = load_obj_mesh(kFuture / "m-desk-big" / "raw_model.obj");
  EXPECT_TRUE(big.texture.empty());
  EXPECT_TRUE(big.uvs.empty());
  EXPECT_EQ(big.positions.size(), 24u * 3);  // 8 corners x 3 face normals each
}

// ---------------------------------------------------------------------------- GLB

tinygltf::Model load_glb(const std::string& bytes) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromMemory(&model, &err, &warn,
                                              reinterpret_cast<const unsigned char*>(bytes.data()),
                                              static_cast<unsigned int>(bytes.size()));
  EXPECT_TRUE(ok) << err << warn;
  EXPECT_TRUE(err.empty()) << err;
  return model;
}

std::vector<float> read_floats(const tinygltf::Model& m, int accessor, int components) {
  const auto& acc = m.accessors.at(static_cast<size_t>(accessor));
  EXPECT_EQ(acc.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const auto& view = m.bufferViews.at(static_cast<size_t>(acc.bufferView));
  const auto& buf = m.buffers.at(static_cast<size_t>(view.buffer));
  std::vector<float> out(acc.count * static_cast<size_t>(components));
  std::memcpy(out.data(), buf.data.data() + view.byteOffset + acc.byteOffset,
              out.size() * sizeof(float));
  return out;
}

Layout bedroom() {
  Layout l;
  l.room_type = "bedroom";
  l.scene_id = "Furnished-1";
  l.floor = FloorPlan::from_points({{-3, -3}, {3, -3}, {3, 3}, {-3, 3}}, {0.0f, 0.0f, 0.0f});
  l.objects.push_back({"double_bed", {0.0f, 0.3f, -1.5f}, {0.9f, 0.3f, 1.0f}, 0.0f});  // m-bed
  l.objects.push_back({"desk", {2.0f, 0.38f, 1.0f}, {0.6f, 0.38f, 0.3f}, 0.8f});       // m-desk
  l.objects.push_back({"desk", {-2.0f, 0.37f, 1.0f}, {0.55f, 0.37f, 0.32f}, -2.5f});   // m-desk
  l.objects.push_back(
      {"wardrobe", {-2.4f, 1.0f, -2.0f}, {0.5f, 1.0f, 0.3f}, 1.5708f});  // m-wardrobe
  l.objects.push_back(
      {"kids_bed", {1.5f, 0.3f, -1.0f}, {0.5f, 0.3f, 1.0f}, 0.0f});  // no model: box
  return l;
}

// Node transform T * R * S applied to a point.
std::array<double, 3> transform(const tinygltf::Node& n, const float* p) {
  double s[3] = {1, 1, 1};
  if (n.scale.size() == 3) s[0] = n.scale[0], s[1] = n.scale[1], s[2] = n.scale[2];
  const double v[3] = {p[0] * s[0], p[1] * s[1], p[2] * s[2]};
  // Quaternion (x, y, z, w) rotation: v + 2 w (q x v) + 2 q x (q x v).
  const double q[3] = {n.rotation.at(0), n.rotation.at(1), n.rotation.at(2)}, w = n.rotation.at(3);
  const double c1[3] = {q[1] * v[2] - q[2] * v[1], q[2] * v[0] - q[0] * v[2],
                        q[0] * v[1] - q[1] * v[0]};
  const double c2[3] = {q[1] * c1[2] - q[2] * c1[1], q[2] * c1[0] - q[0] * c1[2],
                        q[0] * c1[1] - q[1] * c1[0]};
  std::array<double, 3> r{};
  for (int k = 0; k < 3; ++k) r[k] = v[k] + 2 * w * c1[k] + 2 * c2[k] + n.translation.at(k);
  return r;
}

// The largest |local offset| per axis of a node's vertices in its object's frame.
std::array<double, 3> local_extent(const tinygltf::Model& m, const tinygltf::Node& n,
                                   const Object& o) {
  const auto& prim = m.meshes.at(static_cast<size_t>(n.mesh)).primitives.at(0);
  const std::vector<float> pos = read_floats(m, prim.attributes.at("POSITION"), 3);
  std::array<double, 3> ext{};
  for (size_t i = 0; i < pos.size(); i += 3) {
    const auto w = transform(n, &pos[i]);
    // Undo the yaw: rotate_yaw(-yaw) of the offset from the centre.
    const Vec2 local = rotate_yaw({w[0] - o.position.x, w[2] - o.position.z}, -o.yaw);
    ext[0] = std::max(ext[0], std::abs(local.x));
    ext[1] = std::max(ext[1], std::abs(w[1] - o.position.y));
    ext[2] = std::max(ext[2], std::abs(local.z));
  }
  return ext;
}

TEST(FurnitureGlb, ObjectsBecomeTheirRetrievedMeshes) {
  FurnitureCatalog cat(fixture_options());
  const Layout l = bedroom();
  GlbSummary s;
  const std::string bytes = glb_bytes(l, GlbOptions{&cat, FurnitureFit::box}, &s);
  EXPECT_EQ(s.furnished, 4u);
  EXPECT_EQ(s.boxes, 1u);
  EXPECT_EQ(s.models, 3u);  // m-bed, m-desk (twice), m-wardrobe
  EXPECT_EQ(s.textured, 1u);
  EXPECT_EQ(s.boxes_by_class, (std::map<std::string, size_t>{{"kids_bed", 1}}));

  const tinygltf::Model m = load_glb(bytes);
  EXPECT_EQ(m.meshes.size(), 1u + 3u + 1u);  // floor, 3 models, 1 box
  EXPECT_EQ(m.nodes.size(), 1u + 5u + 1u);   // floor, 5 objects, root
  ASSERT_EQ(m.images.size(), 1u);            // m-desk's texture.png, embedded
  EXPECT_EQ(m.images[0].mimeType, "image/png");
  EXPECT_GE(m.images[0].bufferView, 0);
  EXPECT_EQ(m.textures.size(), 1u);
  const std::string png = [] {
    std::ifstream in(kFuture / "m-desk" / "texture.png", std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  const auto& iv = m.bufferViews.at(static_cast<size_t>(m.images[0].bufferView));
  EXPECT_EQ(iv.byteLength, png.size());
  EXPECT_EQ(std::memcmp(m.buffers[0].data.data() + iv.byteOffset, png.data(), png.size()), 0);

  const int desk_mesh = m.nodes.at(2).mesh;
  EXPECT_EQ(m.nodes.at(3).mesh, desk_mesh);  // the two desks share one mesh
  const auto& desk_prim = m.meshes.at(static_cast<size_t>(desk_mesh)).primitives.at(0);
  EXPECT_EQ(desk_prim.attributes.count("TEXCOORD_0"), 1u);
  const auto& desk_mat = m.materials.at(static_cast<size_t>(desk_prim.material));
  EXPECT_EQ(desk_mat.pbrMetallicRoughness.baseColorTexture.index, 0);

  const char* expected_model[] = {"m-bed", "m-desk", "m-desk", "m-wardrobe", nullptr};
  for (size_t i = 0; i < l.objects.size(); ++i) {
    const tinygltf::Node& n = m.nodes.at(i + 1);  // node 0 is the floor
    const Object& o = l.objects[i];
    EXPECT_EQ(n.name, std::to_string(i) + "_" + o.label);
    if (expected_model[i] == nullptr) {
      EXPECT_FALSE(n.extras.Has("model_id"));
      EXPECT_TRUE(n.translation.empty());  // a box: baked vertices as before
      continue;
    }
    EXPECT_EQ(n.extras.Get("model_id").Get<std::string>(), expected_model[i]);
    // Box fit: the mesh fills the object's box exactly, on every axis.
    const auto ext = local_extent(m, n, o);
    EXPECT_NEAR(ext[0], o.half_size.x, 1e-5) << n.name;
    EXPECT_NEAR(ext[1], o.half_size.y, 1e-5) << n.name;
    EXPECT_NEAR(ext[2], o.half_size.z, 1e-5) << n.name;
  }
}

TEST(FurnitureGlb, ModelFitKeepsTheModelsSize) {
  FurnitureCatalog cat(fixture_options());
  const Layout l = bedroom();
  const tinygltf::Model m = load_glb(glb_bytes(l, GlbOptions{&cat, FurnitureFit::model}));
  const tinygltf::Node& wardrobe = m.nodes.at(4);
  EXPECT_TRUE(wardrobe.scale.empty());
  const auto ext = local_extent(m, wardrobe, l.objects[3]);  // m-wardrobe: (0.6, 1.1, 0.3)
  EXPECT_NEAR(ext[0], 0.6, 1e-5);
  EXPECT_NEAR(ext[1], 1.1, 1e-5);
  EXPECT_NEAR(ext[2], 0.3, 1e-5);
}

TEST(FurnitureGlb, FallsBackToBoxes) {
  const fs::path dir = temp_dir("furniture-fallback");
  // A desk whose OBJ has vertices (so it is indexed) but no face: its mesh cannot load.
  write_text(dir / "m-flat" / "raw_model.obj", "v 0 0 0\nv 1 1 1\n");
  write_text(dir / "model_info.json", R"([{"model_id": "m-flat", "category": "Desk"}])");
  FurnitureCatalogOptions o;
  o.future_dir = dir;
  FurnitureCatalog cat(o);
  const Layout l = bedroom();
  GlbSummary s;
  const tinygltf::Model m = load_glb(glb_bytes(l, GlbOptions{&cat, FurnitureFit::box}, &s));
  EXPECT_EQ(s.furnished, 0u);
  EXPECT_EQ(s.boxes, 5u);
  EXPECT_EQ(s.models, 0u);
  EXPECT_EQ(s.boxes_by_class,
            (std::map<std::string, size_t>{
                {"desk", 2}, {"double_bed", 1}, {"kids_bed", 1}, {"wardrobe", 1}}));
  EXPECT_EQ(m.meshes.size(), 6u);  // floor + 5 boxes
  EXPECT_TRUE(m.images.empty());
  // Without a catalogue: exactly today's boxes, no summary per class.
  GlbSummary plain;
  EXPECT_EQ(glb_bytes(l, {}, &plain), glb_bytes(l));
  EXPECT_EQ(plain.boxes, 5u);
  EXPECT_TRUE(plain.boxes_by_class.empty());
}

}  // namespace
}  // namespace cofs
