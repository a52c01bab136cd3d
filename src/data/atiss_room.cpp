// One ATISS room folder (boxes.npz + room_mask.png) <-> Layout (see atiss_room.h).
//
// Reading checks every key the model needs for presence, dtype, shape, agreement of the
// object count L between arrays and finiteness, and names the file and key in each
// error. The metadata keys (uids, jids, scene_*, json_path) are optional on read, and
// room_layout is not needed (the floor mask is re-rendered from the floor plan).
#include "data/atiss_room.h"

#include <png.h>

#include <cmath>
#include <map>

#include "core/error.h"
#include "core/file_io.h"
#include "data/npz.h"
#include "render/floor_mask.h"

namespace cofs {

namespace {

constexpr int kMaskSize = 256;
constexpr int64_t kMaxLayoutSide = 4096;  // room_layout: ATISS writes 256 x 256

class RoomReader {
 public:
  RoomReader(const Npz& z, std::string where) : z_(z), where_(std::move(where)) {}

  const NpyArray& need(const std::string& key) const {
    const auto it = z_.find(key);
    if (it == z_.end()) throw_input_error(where_, "missing key '" + key + "'");
    return it->second;
  }
  const NpyArray* maybe(const std::string& key) const {
    const auto it = z_.find(key);
    return it == z_.end() ? nullptr : &it->second;
  }
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw_input_error(where_, key + ": " + what);
  }
  std::string ctx(const std::string& key) const { return where_ + ": " + key; }

  // Checks the shape against `expect` (-1 = any); returns the shape.
  const std::vector<int64_t>& shape(const std::string& key, const NpyArray& a,
                                    std::vector<int64_t> expect, const std::string& shown) const {
    bool ok = a.shape.size() == expect.size();
    for (size_t i = 0; ok && i < expect.size(); ++i) ok = expect[i] < 0 || expect[i] == a.shape[i];
    if (!ok) fail(key, "shape " + shape_str(a.shape) + ", expected " + shown);
    return a.shape;
  }

  template <typename T>
  void finite(const std::string& key, const std::vector<T>& v, int64_t cols) const {
    for (size_t i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i])) {
        fail(key, "row " + std::to_string(static_cast<int64_t>(i) / cols) + " holds " +
                      std::to_string(v[i]) + " (not finite)");
      }
    }
  }

  std::string optional_string(const std::string& key) const {
    const NpyArray* a = maybe(key);
    return a ? a->to_string(ctx(key)) : std::string();
  }

  // uids / jids: (L,) strings; numpy saves an empty list as float64 (0,).
  std::vector<std::string> optional_strings(const std::string& key, int64_t L) const {
    const NpyArray* a = maybe(key);
    if (!a) return {};
    if (a->numel() == 0 && L == 0) return {};
    if (a->shape.size() != 1 || a->shape[0] != L) {
      fail(key, "shape " + shape_str(a->shape) + ", expected (" + std::to_string(L) + ",)");
    }
    return a->to_strings(ctx(key));
  }

 private:
  const Npz& z_;
  std::string where_;
};

// The shapes of a boxes.npz (from its headers): every key the model needs, and the
// object count L agreeing between them. room_layout is not read, only bounded.
void check_room_shapes(const RoomReader& r, int64_t C) {
  const NpyArray& cl = r.need("class_labels");
  if (cl.shape.size() != 2 || cl.shape[1] != C) {
    r.fail("class_labels", "shape " + shape_str(cl.shape) + ", expected (L, " + std::to_string(C) +
                               ") for the " + std::to_string(C) + " class labels of the dataset");
  }
  const int64_t L = cl.shape[0];
  const std::string Ls = std::to_string(L);
  const NpyArray& an = r.need("angles");
  r.shape("translations", r.need("translations"), {L, 3}, "(" + Ls + ", 3)");
  r.shape("sizes", r.need("sizes"), {L, 3}, "(" + Ls + ", 3)");
  if (an.shape.size() == 1)
    r.shape("angles", an, {L}, "(" + Ls + ", 1)");
  else
    r.shape("angles", an, {L, 1}, "(" + Ls + ", 1)");
  r.shape("floor_plan_vertices", r.need("floor_plan_vertices"), {-1, 3}, "(V, 3)");
  r.shape("floor_plan_faces", r.need("floor_plan_faces"), {-1, 3}, "(F, 3)");
  r.shape("floor_plan_centroid", r.need("floor_plan_centroid"), {3}, "(3,)");
  if (const NpyArray* m = r.maybe("room_layout")) {
    const auto& d = m->shape;
    const bool ok = (d.size() == 2 || (d.size() == 3 && d[2] == 1)) && d[0] <= kMaxLayoutSide &&
                    d[1] <= kMaxLayoutSide;
    if (!ok) {
      r.fail("room_layout", "shape " + shape_str(d) + ", expected (H, W, 1) with H, W <= " +
                                std::to_string(kMaxLayoutSide));
    }
  }
}

std::string encode_gray_png(const std::vector<uint8_t>& pixels, int width, int height) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  img.width = static_cast<png_uint_32>(width);
  img.height = static_cast<png_uint_32>(height);
  img.format = PNG_FORMAT_GRAY;
  png_alloc_size_t size = 0;
  if (!png_image_write_to_memory(&img, nullptr, &size, 0, pixels.data(), 0, nullptr)) {
    throw std::runtime_error(std::string("PNG encoding failed: ") + img.message);
  }
  std::string out(size, '\0');
  if (!png_image_write_to_memory(&img, out.data(), &size, 0, pixels.data(), 0, nullptr)) {
    throw std::runtime_error(std::string("PNG encoding failed: ") + img.message);
  }
  out.resize(size);
  return out;
}

}  // namespace

Layout read_atiss_room(const std::filesystem::path& path,
                       const std::vector<std::string>& class_labels, AtissRoomInfo* info) {
  std::error_code ec;
  const std::filesystem::path npz_path =
      std::filesystem::is_directory(path, ec) ? path / "boxes.npz" : path;
  const std::string where = npz_path.string();
  // Object types are the class labels without the trailing "start" / "end" tokens.
  size_t n_types = class_labels.size();
  while (n_types > 0 &&
         (class_labels[n_types - 1] == "start" || class_labels[n_types - 1] == "end"))
    --n_types;
  const int64_t C = static_cast<int64_t>(class_labels.size());

  // Keys, shapes and the object count L are checked from the .npy headers,
  // before any array is inflated.
  NpzLimits limits;
  limits.check = [&](const Npz& headers) { check_room_shapes(RoomReader(headers, where), C); };
  const Npz z = read_npz(npz_path, limits);
  const RoomReader r(z, where);
  const NpyArray& cl = r.need("class_labels");
  const int64_t L = cl.shape[0];
  const NpyArray& tr = r.need("translations");
  const NpyArray& sz = r.need("sizes");
  const NpyArray& an = r.need("angles");

  const std::vector<float> onehot = cl.to_float(r.ctx("class_labels"));
  const std::vector<float> t = tr.to_float(r.ctx("translations"));
  const std::vector<float> s = sz.to_float(r.ctx("sizes"));
  const std::vector<float> a = an.to_float(r.ctx("angles"));
  r.finite("class_labels", onehot, C);
  r.finite("translations", t, 3);
  r.finite("sizes", s, 3);
  r.finite("angles", a, 1);

  Layout out;
  out.objects.resize(static_cast<size_t>(L));
  for (int64_t i = 0; i < L; ++i) {
    const float* row = onehot.data() + i * C;
    int64_t best = 0;
    for (int64_t k = 1; k < C; ++k) {
      if (row[k] > row[best]) best = k;
    }
    const std::string rs = "row " + std::to_string(i);
    if (C == 0 || !(row[best] > 0.0f)) r.fail("class_labels", rs + " is all zero (no class)");
    for (int64_t k = 0; k < C; ++k) {
      if (k != best && row[k] == row[best]) {
        r.fail("class_labels", rs + " is not one-hot (classes " + std::to_string(best) + " and " +
                                   std::to_string(k) + " tie)");
      }
    }
    if (best >= static_cast<int64_t>(n_types)) {
      r.fail("class_labels",
             rs + " is the '" + class_labels[static_cast<size_t>(best)] + "' token, not an object");
    }
    Object& o = out.objects[static_cast<size_t>(i)];
    o.label = class_labels[static_cast<size_t>(best)];
    o.position = {t[static_cast<size_t>(3 * i)], t[static_cast<size_t>(3 * i + 1)],
                  t[static_cast<size_t>(3 * i + 2)]};
    o.half_size = {s[static_cast<size_t>(3 * i)], s[static_cast<size_t>(3 * i + 1)],
                   s[static_cast<size_t>(3 * i + 2)]};
    o.yaw = a[static_cast<size_t>(i)];
    for (int k = 0; k < 3; ++k) {
      if (!(s[static_cast<size_t>(3 * i + k)] > 0.0f)) {
        r.fail("sizes", rs + " has the half size " +
                            std::to_string(s[static_cast<size_t>(3 * i + k)]) + " (must be > 0)");
      }
    }
  }

  // Floor plan: world-coordinate triangles minus the centroid.
  const NpyArray& fv = r.need("floor_plan_vertices");
  const NpyArray& ff = r.need("floor_plan_faces");
  const NpyArray& fc = r.need("floor_plan_centroid");
  const std::vector<double> vv = fv.to_double(r.ctx("floor_plan_vertices"));
  const std::vector<int64_t> fi = ff.to_int(r.ctx("floor_plan_faces"));
  const std::vector<double> cc = fc.to_double(r.ctx("floor_plan_centroid"));
  r.finite("floor_plan_vertices", vv, 3);
  r.finite("floor_plan_centroid", cc, 3);
  if (ff.shape[0] == 0) r.fail("floor_plan_faces", "no triangles");
  std::vector<std::array<double, 3>> verts(vv.size() / 3);
  for (size_t i = 0; i < verts.size(); ++i) verts[i] = {vv[3 * i], vv[3 * i + 1], vv[3 * i + 2]};
  std::vector<std::array<int64_t, 3>> faces(fi.size() / 3);
  for (size_t i = 0; i < faces.size(); ++i) faces[i] = {fi[3 * i], fi[3 * i + 1], fi[3 * i + 2]};
  const Vec3 centroid{static_cast<float>(cc[0]), static_cast<float>(cc[1]),
                      static_cast<float>(cc[2])};
  try {
    out.floor = FloorPlan::from_triangles(verts, faces, centroid);
  } catch (const InputError& e) {
    rethrow_with_context(where, e);
  }

  AtissRoomInfo meta;
  meta.scene_id = r.optional_string("scene_id");
  meta.scene_uid = r.optional_string("scene_uid");
  meta.json_path = r.optional_string("json_path");
  meta.scene_type = r.optional_string("scene_type");
  meta.uids = r.optional_strings("uids", L);
  meta.jids = r.optional_strings("jids", L);
  out.scene_id = meta.scene_id;
  out.room_type = meta.scene_type;
  if (info) *info = std::move(meta);
  return out;
}

void write_atiss_room(const std::filesystem::path& room_dir, const Layout& layout,
                      const std::vector<std::string>& class_labels, float room_side,
                      const AtissRoomInfo& info) {
  const std::string where = room_dir.string();
  try {
    validate_layout(layout);
  } catch (const InputError& e) {
    rethrow_with_context(where, e);
  }
  if (layout.floor.empty()) throw_input_error(where, "the layout has no floor plan");
  size_t n_types = class_labels.size();
  while (n_types > 0 &&
         (class_labels[n_types - 1] == "start" || class_labels[n_types - 1] == "end"))
    --n_types;
  std::map<std::string, size_t> index;
  for (size_t k = 0; k < n_types; ++k) index.emplace(class_labels[k], k);

  const size_t L = layout.objects.size(), C = class_labels.size();
  const auto Li = static_cast<int64_t>(L);
  std::vector<float> onehot(L * C, 0.0f), t(L * 3), s(L * 3), a(L);
  for (size_t i = 0; i < L; ++i) {
    const Object& o = layout.objects[i];
    const auto it = index.find(o.label);
    if (it == index.end()) {
      throw_input_error(where, "object " + std::to_string(i) + " has the class '" + o.label +
                                   "', which is not in the dataset's class labels");
    }
    onehot[i * C + it->second] = 1.0f;
    t[3 * i] = o.position.x;
    t[3 * i + 1] = o.position.y;
    t[3 * i + 2] = o.position.z;
    s[3 * i] = o.half_size.x;
    s[3 * i + 1] = o.half_size.y;
    s[3 * i + 2] = o.half_size.z;
    a[i] = o.yaw;
  }
  std::vector<std::array<double, 3>> verts = info.floor_vertices;
  std::vector<std::array<int64_t, 3>> faces = info.floor_faces;
  if (faces.empty()) {
    verts.clear();
    layout.floor.to_triangles(verts, faces);
  }
  std::vector<double> vv;
  vv.reserve(verts.size() * 3);
  for (const auto& v : verts) vv.insert(vv.end(), v.begin(), v.end());
  std::vector<int64_t> fi;
  fi.reserve(faces.size() * 3);
  for (const auto& f : faces) fi.insert(fi.end(), f.begin(), f.end());
  const std::vector<uint8_t> mask = rasterize_floor_mask(layout.floor, room_side, kMaskSize, false);

  auto strings_or_empty = [&](const std::vector<std::string>& v, const char* key) {
    if (v.empty()) return NpyArray::from_strings(std::vector<std::string>(L), {Li});
    if (v.size() != L) {
      throw std::invalid_argument(where + ": AtissRoomInfo::" + key + " has " +
                                  std::to_string(v.size()) + " entries for " + std::to_string(L) +
                                  " objects");
    }
    return NpyArray::from_strings(v, {Li});
  };
  const std::string scene_id = info.scene_id.empty() ? layout.scene_id : info.scene_id;
  const std::string scene_type = info.scene_type.empty() ? layout.room_type : info.scene_type;
  const std::string scene_uid =
      info.scene_uid.empty() ? info.json_path + "_" + scene_id : info.scene_uid;

  Npz z;
  z["uids"] = strings_or_empty(info.uids, "uids");
  z["jids"] = strings_or_empty(info.jids, "jids");
  z["scene_id"] = NpyArray::from_string(scene_id);
  z["scene_uid"] = NpyArray::from_string(scene_uid);
  z["scene_type"] = NpyArray::from_string(scene_type);
  z["json_path"] = NpyArray::from_string(info.json_path);
  z["room_layout"] = NpyArray::from_uint8(mask, {kMaskSize, kMaskSize, 1});
  z["floor_plan_vertices"] = NpyArray::from_double(vv, {static_cast<int64_t>(verts.size()), 3});
  z["floor_plan_faces"] = NpyArray::from_int64(fi, {static_cast<int64_t>(faces.size()), 3});
  const std::array<double, 3> centroid = info.floor_centroid.value_or(std::array<double, 3>{
      layout.floor.centroid.x, layout.floor.centroid.y, layout.floor.centroid.z});
  z["floor_plan_centroid"] = NpyArray::from_double({centroid[0], centroid[1], centroid[2]}, {3});
  z["class_labels"] = NpyArray::from_float(onehot, {Li, static_cast<int64_t>(C)});
  z["translations"] = NpyArray::from_float(t, {Li, 3});
  z["sizes"] = NpyArray::from_float(s, {Li, 3});
  z["angles"] = NpyArray::from_float(a, {Li, 1});

  write_npz(room_dir / "boxes.npz", z, true);
  write_file_atomic(room_dir / "room_mask.png", encode_gray_png(mask, kMaskSize, kMaskSize));
}

}  // namespace cofs
