// 3D-FRONT house / 3D-FUTURE model_info parsing and piece boxes (see front_house.h).
//
// The house is parsed by nlohmann::json with a parser callback that drops what we never
// read: uv and normal of every mesh, and xyz / faces of meshes that are not floors (at
// the key when the type came first, else when the mesh object closes). Schema problems
// name the JSON path ("scene.room[2].children[5].pos: ...").
#include "data/front_house.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "core/constants.h"
#include "core/error.h"
#include "data/front_categories.h"

namespace cofs {

namespace {

using json = nlohmann::json;

struct Mesh {
  std::string type;
  std::vector<std::array<double, 3>> xyz;
  std::vector<std::array<int64_t, 3>> faces;
  std::string error;  // a malformed floor mesh: why
};

const json* field(const json& obj, const char* key) {
  if (!obj.is_object()) return nullptr;
  const auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

std::string string_field(const json& obj, const char* key, const std::string& ctx) {
  const json* v = field(obj, key);
  if (!v || !v->is_string()) throw InputError(ctx + "." + key + ": expected a string");
  return v->get<std::string>();
}

template <size_t N>
std::array<double, N> numbers_field(const json& obj, const char* key, const std::string& ctx) {
  const json* v = field(obj, key);
  if (!v || !v->is_array() || v->size() != N) {
    throw InputError(ctx + "." + key + ": expected " + std::to_string(N) + " numbers");
  }
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) {
    const json& e = (*v)[i];
    if (!e.is_number() || !std::isfinite(e.get<double>())) {
      throw InputError(ctx + "." + key + "[" + std::to_string(i) + "]: expected a finite number");
    }
    out[i] = e.get<double>();
  }
  return out;
}

// Python truthiness of ff["valid"] for the JSON values it takes.
bool truthy(const json& v) {
  if (v.is_boolean()) return v.get<bool>();
  if (v.is_number()) return v.get<double>() != 0.0;
  if (v.is_string()) return !v.get<std::string>().empty();
  if (v.is_array() || v.is_object()) return !v.empty();
  return false;
}

Mesh parse_floor_mesh(const json& m, const std::string& ctx) {
  Mesh out;
  out.type = "Floor";
  const json* xyz = field(m, "xyz");
  const json* faces = field(m, "faces");
  if (!xyz || !xyz->is_array() || xyz->size() % 3 != 0) {
    out.error = ctx + ".xyz: expected a flat array of 3 * V numbers";
    return out;
  }
  if (!faces || !faces->is_array() || faces->size() % 3 != 0) {
    out.error = ctx + ".faces: expected a flat array of 3 * F indices";
    return out;
  }
  out.xyz.resize(xyz->size() / 3);
  for (size_t i = 0; i < xyz->size(); ++i) {
    const json& e = (*xyz)[i];
    if (!e.is_number() || !std::isfinite(e.get<double>())) {
      out.error = ctx + ".xyz[" + std::to_string(i) + "]: expected a finite number";
      return out;
    }
    out.xyz[i / 3][i % 3] = e.get<double>();
  }
  out.faces.resize(faces->size() / 3);
  for (size_t i = 0; i < faces->size(); ++i) {
    const json& e = (*faces)[i];
    if (!e.is_number_integer() || e.get<int64_t>() < 0 ||
        e.get<int64_t>() >= static_cast<int64_t>(out.xyz.size())) {
      out.error = ctx + ".faces[" + std::to_string(i) + "]: expected a vertex index below " +
                  std::to_string(out.xyz.size());
      return out;
    }
    out.faces[i / 3][i % 3] = e.get<int64_t>();
  }
  return out;
}

// The JSON text with the unread mesh arrays dropped during the parse.
json parse_pruned(std::string_view text, const std::string& where) {
  std::string root_key, mesh_key, mesh_type;
  auto cb = [&](int depth, json::parse_event_t ev, json& parsed) -> bool {
    using E = json::parse_event_t;
    if (ev == E::key && depth == 1) {
      root_key = parsed.is_string() ? parsed.get<std::string>() : "";
      return true;
    }
    if (root_key != "mesh") return true;
    if (ev == E::object_start && depth == 2) mesh_type.clear();
    if (ev == E::key && depth == 3 && parsed.is_string()) {
      mesh_key = parsed.get<std::string>();
      if (mesh_key == "uv" || mesh_key == "normal") return false;
      if ((mesh_key == "xyz" || mesh_key == "faces") && !mesh_type.empty() && mesh_type != "Floor")
        return false;
    }
    if (ev == E::value && depth == 3 && mesh_key == "type" && parsed.is_string()) {
      mesh_type = parsed.get<std::string>();
    }
    if (ev == E::object_end && depth == 2 && parsed.is_object()) {
      const json* t = field(parsed, "type");
      if (!t || !t->is_string() || t->get<std::string>() != "Floor") {
        parsed.erase("xyz");
        parsed.erase("faces");
      }
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), cb);
  } catch (const json::exception& e) {
    throw_input_error(where, std::string("malformed JSON: ") + e.what());
  }
}

}  // namespace

FrontHouse parse_front_house(std::string_view text, const std::string& json_path,
                             const std::string& where) {
  const json doc = parse_pruned(text, where);
  if (!doc.is_object()) throw_input_error(where, "expected a JSON object");
  FrontHouse house;
  house.json_path = json_path;

  // furniture: uid -> jid of the valid pieces (a later entry with the same uid wins).
  std::unordered_map<std::string, std::string> furniture;
  const json* fur = field(doc, "furniture");
  if (!fur || !fur->is_array()) throw_input_error(where, "furniture: expected an array");
  for (size_t i = 0; i < fur->size(); ++i) {
    const json& f = (*fur)[i];
    const std::string ctx = "furniture[" + std::to_string(i) + "]";
    if (!f.is_object()) throw_input_error(where, ctx + ": expected an object");
    const json* valid = field(f, "valid");
    if (!valid || !truthy(*valid)) continue;
    try {
      furniture[string_field(f, "uid", ctx)] = string_field(f, "jid", ctx);
    } catch (const InputError& e) {
      rethrow_with_context(where, e);
    }
  }

  std::unordered_map<std::string, Mesh> meshes;
  const json* mesh = field(doc, "mesh");
  if (!mesh || !mesh->is_array()) throw_input_error(where, "mesh: expected an array");
  for (size_t i = 0; i < mesh->size(); ++i) {
    const json& m = (*mesh)[i];
    const std::string ctx = "mesh[" + std::to_string(i) + "]";
    std::string uid;
    try {
      uid = string_field(m, "uid", ctx);
    } catch (const InputError& e) {
      rethrow_with_context(where, e);
    }
    const json* t = field(m, "type");
    if (t && t->is_string() && t->get<std::string>() == "Floor") {
      meshes[uid] = parse_floor_mesh(m, ctx);
    } else {
      meshes[uid] = Mesh{t && t->is_string() ? t->get<std::string>() : "", {}, {}, {}};
    }
  }

  const json* scene = field(doc, "scene");
  const json* rooms = scene ? field(*scene, "room") : nullptr;
  if (!rooms || !rooms->is_array()) throw_input_error(where, "scene.room: expected an array");
  for (size_t r = 0; r < rooms->size(); ++r) {
    const json& rr = (*rooms)[r];
    const std::string rctx = "scene.room[" + std::to_string(r) + "]";
    FrontRoom room;
    try {
      room.type = string_field(rr, "type", rctx);
      room.instance_id = string_field(rr, "instanceid", rctx);
    } catch (const InputError& e) {
      rethrow_with_context(where, e);
    }
    try {
      const json* children = field(rr, "children");
      if (!children || !children->is_array())
        throw InputError(rctx + ".children: expected an array");
      for (size_t c = 0; c < children->size(); ++c) {
        const json& cc = (*children)[c];
        const std::string cctx = rctx + ".children[" + std::to_string(c) + "]";
        const std::string ref = string_field(cc, "ref", cctx);
        if (const auto f = furniture.find(ref); f != furniture.end()) {
          FrontPiece p;
          p.uid = ref;
          p.jid = f->second;
          p.pos = numbers_field<3>(cc, "pos", cctx);
          p.rot = numbers_field<4>(cc, "rot", cctx);
          p.scale = numbers_field<3>(cc, "scale", cctx);
          for (double s : p.scale) {
            if (s < kFrontMinScale || s > kFrontMaxScale) {
              room.invalid = "scale_out_of_range: piece " + ref + " (model " + p.jid +
                             ") has the scale " + std::to_string(s);
              break;
            }
          }
          if (!room.invalid.empty()) break;  // ATISS stops reading the room here
          room.pieces.push_back(std::move(p));
        } else if (const auto m = meshes.find(ref);
                   m != meshes.end() && m->second.type == "Floor") {
          if (!m->second.error.empty()) throw InputError(m->second.error);
          const auto base = static_cast<int64_t>(room.floor_vertices.size());
          room.floor_vertices.insert(room.floor_vertices.end(), m->second.xyz.begin(),
                                     m->second.xyz.end());
          for (auto t : m->second.faces)
            room.floor_faces.push_back({t[0] + base, t[1] + base, t[2] + base});
        }
      }
    } catch (const InputError& e) {
      room.invalid = std::string("malformed_room: ") + e.what();
    }
    house.rooms.push_back(std::move(room));
  }
  return house;
}

std::map<std::string, std::string> parse_front_model_info(std::string_view text,
                                                          const std::string& where) {
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {
    throw_input_error(where, std::string("malformed JSON: ") + e.what());
  }
  if (!doc.is_array()) throw_input_error(where, "expected a JSON array of models");
  std::map<std::string, std::string> out;
  for (size_t i = 0; i < doc.size(); ++i) {
    const json& m = doc[i];
    const std::string ctx = "[" + std::to_string(i) + "]";
    if (!m.is_object()) throw_input_error(where, ctx + ": expected an object");
    const json* id = field(m, "model_id");
    if (!id || !id->is_string()) throw_input_error(where, ctx + ".model_id: expected a string");
    const json* cat = field(m, "category");
    if (cat && !cat->is_null() && !cat->is_string()) {
      throw_input_error(where, ctx + ".category: expected a string or null");
    }
    out[id->get<std::string>()] =
        cat && cat->is_string() ? normalize_front_category(cat->get<std::string>()) : "";
  }
  return out;
}

FrontBox front_piece_box(const FrontPiece& p, const ObjBounds& model) {
  const double y = p.rot[1], z = p.rot[2], w = std::clamp(p.rot[3], -1.0, 1.0);
  if (std::abs(z) > 1e-6) {
    throw InputError("piece " + p.uid + " (model " + p.jid +
                     ") is not rotated about +y only (quaternion " + std::to_string(p.rot[0]) +
                     ", " + std::to_string(p.rot[1]) + ", " + std::to_string(p.rot[2]) + ", " +
                     std::to_string(p.rot[3]) + ")");
  }
  FrontBox b;
  // axis = (-z, y, 0): no rotation when its components sum to 0 (ATISS's test).
  if (y - z != 0.0) {
    double theta = 2.0 * std::acos(w);
    if (theta >= kPi) theta -= 2.0 * kPi;
    b.yaw = (y > 0 ? 1.0 : -1.0) * theta;
  }
  const double c = std::cos(b.yaw), s = std::sin(b.yaw);
  for (int k = 0; k < 3; ++k) {
    b.lo[k] = std::numeric_limits<double>::infinity();
    b.hi[k] = -std::numeric_limits<double>::infinity();
  }
  // The 8 corners, scaled, rotated about +y ((x, z) -> (c x + s z, -s x + c z)), moved.
  for (int i = 0; i < 8; ++i) {
    const double lx = ((i & 4) ? model.max[0] : model.min[0]) * p.scale[0];
    const double ly = ((i & 2) ? model.max[1] : model.min[1]) * p.scale[1];
    const double lz = ((i & 1) ? model.max[2] : model.min[2]) * p.scale[2];
    const std::array<double, 3> v{c * lx + s * lz + p.pos[0], ly + p.pos[1],
                                  -s * lx + c * lz + p.pos[2]};
    for (int k = 0; k < 3; ++k) {
      b.centre[k] += v[k] / 8.0;
      b.lo[k] = std::min(b.lo[k], v[k]);
      b.hi[k] = std::max(b.hi[k], v[k]);
    }
  }
  for (int k = 0; k < 3; ++k)
    b.half[k] = std::abs(p.scale[k]) * (model.max[k] - model.min[k]) / 2.0;
  return b;
}

std::array<double, 3> front_floor_centroid(const std::vector<std::array<double, 3>>& vertices) {
  if (vertices.empty()) return {0, 0, 0};
  std::array<double, 3> lo = vertices[0], hi = vertices[0];
  for (const auto& v : vertices) {
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], v[k]);
      hi[k] = std::max(hi[k], v[k]);
    }
  }
  return {(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};
}

}  // namespace cofs
