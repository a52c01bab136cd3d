// OBJ -> ObjMesh (see obj_mesh.h). tinyobjloader is Debian's compiled library:
// TINYOBJLOADER_IMPLEMENTATION is not defined here.
#include "export/obj_mesh.h"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <tuple>

#include "core/error.h"

namespace cofs {

namespace fs = std::filesystem;

namespace {

bool is_image(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  std::error_code ec;
  return (ext == ".png" || ext == ".jpg" || ext == ".jpeg") && fs::is_regular_file(p, ec);
}

fs::path find_texture(const fs::path& obj, const std::vector<tinyobj::material_t>& materials) {
  const fs::path dir = obj.parent_path();
  if (!materials.empty() && !materials[0].diffuse_texname.empty()) {
    const fs::path named = dir / materials[0].diffuse_texname;
    if (is_image(named)) return named;
  }
  const fs::path beside = dir / "texture.png";
  return is_image(beside) ? beside : fs::path();
}

}  // namespace

ObjMesh load_obj_mesh(const fs::path& obj) {
  std::error_code ec;
  if (!fs::is_regular_file(obj, ec)) throw InputError(obj.string() + ": missing");
  tinyobj::attrib_t attrib;
  std::vector<tinyobj::shape_t> shapes;
  std::vector<tinyobj::material_t> materials;
  std::string warn, err;
  const std::string base = obj.parent_path().string() + "/";
  if (!tinyobj::LoadObj(&attrib, &shapes, &materials, &warn, &err, obj.string().c_str(),
                        base.c_str(),
                        /*triangulate=*/true)) {
    throw InputError(obj.string() + ": " + (err.empty() ? std::string("cannot be read") : err));
  }
  const size_t nv = attrib.vertices.size() / 3, nn = attrib.normals.size() / 3,
               nt = attrib.texcoords.size() / 2;

  ObjMesh m;
  constexpr float kInf = std::numeric_limits<float>::infinity();
  m.min = {kInf, kInf, kInf};
  m.max = {-kInf, -kInf, -kInf};
  // (vertex, normal or -1 - triangle for a flat normal, texcoord or -1) -> output vertex
  std::map<std::tuple<int64_t, int64_t, int64_t>, uint32_t> seen;
  int64_t triangle = 0;
  for (const auto& shape : shapes) {
    const auto& idx = shape.mesh.indices;
    size_t offset = 0;
    for (const unsigned char fv : shape.mesh.num_face_vertices) {
      if (fv != 3) {  // lines / points survive triangulation as such: skip them
        offset += fv;
        continue;
      }
      const tinyobj::index_t* c = &idx[offset];
      offset += 3;
      bool ok = true;
      for (int k = 0; k < 3; ++k)
        ok = ok && c[k].vertex_index >= 0 && static_cast<size_t>(c[k].vertex_index) < nv;
      if (!ok) throw InputError(obj.string() + ": face with a vertex index out of range");
      const float* p[3];
      for (int k = 0; k < 3; ++k)
        p[k] = &attrib.vertices[3 * static_cast<size_t>(c[k].vertex_index)];
      // Flat normal of the triangle: (p1 - p0) x (p2 - p0), normalised; +y if degenerate.
      const float e1[3] = {p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
      const float e2[3] = {p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
      float fn[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                     e1[0] * e2[1] - e1[1] * e2[0]};
      const float len = std::sqrt(fn[0] * fn[0] + fn[1] * fn[1] + fn[2] * fn[2]);
      if (len > 0.0f && std::isfinite(len)) {
        for (float& v : fn) v /= len;
      } else {
        fn[0] = 0.0f, fn[1] = 1.0f, fn[2] = 0.0f;
      }
      for (int k = 0; k < 3; ++k) {
        const int ni = c[k].normal_index, ti = c[k].texcoord_index;
        const bool has_n = ni >= 0 && static_cast<size_t>(ni) < nn;
        const bool has_t = ti >= 0 && static_cast<size_t>(ti) < nt;
        const auto key = std::make_tuple(static_cast<int64_t>(c[k].vertex_index),
                                         has_n ? static_cast<int64_t>(ni) : -1 - triangle,
                                         has_t ? static_cast<int64_t>(ti) : int64_t{-1});
        auto [it, inserted] = seen.emplace(key, static_cast<uint32_t>(m.positions.size() / 3));
        if (inserted) {
          for (int a = 0; a < 3; ++a) {
            m.positions.push_back(p[k][a]);
            m.min[a] = std::min(m.min[a], p[k][a]);
            m.max[a] = std::max(m.max[a], p[k][a]);
          }
          if (has_n) {
            const float* n = &attrib.normals[3 * static_cast<size_t>(ni)];
            const float l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            for (int a = 0; a < 3; ++a) m.normals.push_back(l > 0.0f ? n[a] / l : fn[a]);
          } else {
            m.normals.insert(m.normals.end(), fn, fn + 3);
          }
          const float* t = has_t ? &attrib.texcoords[2 * static_cast<size_t>(ti)] : nullptr;
          m.uvs.push_back(t ? t[0] : 0.0f);
          m.uvs.push_back(t ? 1.0f - t[1] : 0.0f);
        }
        m.indices.push_back(it->second);
      }
      ++triangle;
    }
  }
  if (m.indices.empty()) throw InputError(obj.string() + ": no triangles");
  for (float v : m.positions) {
    if (!std::isfinite(v)) throw InputError(obj.string() + ": non-finite vertex");
  }
  if (nt == 0) {
    m.uvs.clear();
  } else {
    m.texture = find_texture(obj, materials);
  }
  return m;
}

}  // namespace cofs
