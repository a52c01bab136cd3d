#include "layout/condition.h"

#include <nlohmann/json.hpp>

#include <cmath>

#include "core/error.h"
#include "core/file_io.h"
#include "layout/room_type.h"

namespace cofs {

namespace {

using Json = nlohmann::json;

const char* const kAxes[3] = {"x", "y", "z"};

float number_at(const Json& v, const std::string& path) {
  if (!v.is_number()) throw InputError(path + ": expected a number, got " + v.dump());
  const double d = v.get<double>();
  if (!std::isfinite(d) || std::abs(d) > 1e4)
    throw InputError(path + ": value " + v.dump() + " is out of range");
  return static_cast<float>(d);
}

// A 3-vector with optional components: [x, y, z] with nulls, or {"x": .., "z": ..}.
std::array<std::optional<float>, 3> read_vec3(const Json& v, const std::string& path) {
  std::array<std::optional<float>, 3> out;
  if (v.is_array()) {
    if (v.size() != 3)
      throw InputError(path + ": expected 3 values, got " + std::to_string(v.size()));
    for (size_t i = 0; i < 3; ++i) {
      if (!v[i].is_null()) out[i] = number_at(v[i], path + "[" + std::to_string(i) + "]");
    }
  } else if (v.is_object()) {
    for (const auto& [k, x] : v.items()) {
      int axis = -1;
      for (int i = 0; i < 3; ++i) {
        if (k == kAxes[i]) axis = i;
      }
      if (axis < 0) throw InputError(path + ": unknown component '" + k + "' (use x, y, z)");
      if (!x.is_null()) out[static_cast<size_t>(axis)] = number_at(x, path + "." + k);
    }
  } else {
    throw InputError(path + ": expected [x, y, z] or {\"x\": ...}, got " + v.dump());
  }
  return out;
}

}  // namespace

bool ObjectCondition::empty() const {
  if (label) return false;
  for (const auto& v : values) {
    if (v) return false;
  }
  return true;
}

bool ObjectCondition::complete() const {
  if (!label) return false;
  for (const auto& v : values) {
    if (!v) return false;
  }
  return true;
}

ObjectCondition ObjectCondition::from_object(const Object& o) {
  ObjectCondition c;
  c.label = o.label;
  const AttrValues v = attr_values(o);
  for (size_t i = 0; i < v.size(); ++i) c.values[i] = v[i];
  return c;
}

LayoutCondition condition_from_json(std::string_view text, const std::string& where) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(where + ": not valid JSON: " + std::string(e.what()));
  }
  if (!j.is_object()) throw InputError(where + ": a condition must be a JSON object");
  LayoutCondition c;
  try {
    for (const auto& [k, v] : j.items()) {
      if (k == "format") {
        if (v != "cofs-condition")
          throw InputError("format: expected \"cofs-condition\", got " + v.dump());
      } else if (k == "version") {
        if (v != 1) throw InputError("version: only version 1 is supported, got " + v.dump());
      } else if (k == "room_type") {
        if (!v.is_string()) throw InputError("room_type: expected a string");
        c.room_type = room_type(v.get<std::string>()).name;
      } else if (k == "n_objects") {
        if (!v.is_number_integer() || v.get<int64_t>() < 1 || v.get<int64_t>() > 1000) {
          throw InputError("n_objects: expected an integer in [1, 1000], got " + v.dump());
        }
        c.n_objects = v.get<int>();
      } else if (k == "objects") {
        if (!v.is_array()) throw InputError("objects: expected an array");
      } else {
        throw InputError("unknown field '" + k + "'");
      }
    }
    const RoomType* rt = c.room_type.empty() ? nullptr : &room_type(c.room_type);
    if (j.contains("objects")) {
      const Json& objs = j["objects"];
      for (size_t i = 0; i < objs.size(); ++i) {
        const std::string p = "objects[" + std::to_string(i) + "]";
        const Json& o = objs[i];
        if (!o.is_object()) throw InputError(p + ": expected an object");
        ObjectCondition oc;
        bool have_size = false, have_half = false;
        for (const auto& [k, v] : o.items()) {
          if (k == "class") {
            if (!v.is_string() || v.get<std::string>().empty())
              throw InputError(p + ".class: expected a class name");
            if (rt != nullptr && rt->class_index(v.get<std::string>()) < 0) {
              throw InputError(p + ".class: unknown class '" + v.get<std::string>() +
                               "' for room type " + rt->name);
            }
            oc.label = v.get<std::string>();
          } else if (k == "position") {
            const auto pos = read_vec3(v, p + ".position");
            for (size_t a = 0; a < 3; ++a) oc.values[a] = pos[a];
          } else if (k == "size" || k == "half_size") {
            const auto s = read_vec3(v, p + "." + k);
            const float scale = k == "size" ? 0.5f : 1.0f;
            (k == "size" ? have_size : have_half) = true;
            for (size_t a = 0; a < 3; ++a) {
              if (!s[a]) continue;
              if (!(*s[a] > 0.0f)) {
                throw InputError(p + "." + k + "." + kAxes[a] + ": must be > 0, got " +
                                 std::to_string(*s[a]));
              }
              oc.values[3 + a] = *s[a] * scale;
            }
          } else if (k == "yaw" || k == "yaw_deg") {
            if (oc.values[6]) throw InputError(p + ": give yaw or yaw_deg, not both");
            const float y = number_at(v, p + "." + k);
            oc.values[6] = wrap_angle(k == "yaw" ? y : static_cast<float>(y * M_PI / 180.0));
          } else {
            throw InputError(p + ": unknown field '" + k + "'");
          }
        }
        if (have_size && have_half) throw InputError(p + ": give size or half_size, not both");
        c.objects.push_back(std::move(oc));
      }
    }
    if (c.n_objects > 0 && c.n_objects < static_cast<int>(c.objects.size())) {
      throw InputError("n_objects (" + std::to_string(c.n_objects) + ") is smaller than the " +
                       std::to_string(c.objects.size()) + " objects listed");
    }
  } catch (const InputError& e) {
    rethrow_with_context(where, e);
  }
  return c;
}

LayoutCondition read_condition_json(const std::filesystem::path& path) {
  return condition_from_json(read_file(path), path.string());
}

std::string condition_to_json(const LayoutCondition& c) {
  Json j;
  j["format"] = "cofs-condition";
  j["version"] = 1;
  if (!c.room_type.empty()) j["room_type"] = c.room_type;
  if (c.n_objects > 0) j["n_objects"] = c.n_objects;
  j["objects"] = Json::array();
  for (const auto& o : c.objects) {
    Json jo = Json::object();
    if (o.label) jo["class"] = *o.label;
    auto vec = [&](size_t base) {
      Json v = Json::array();
      for (size_t a = 0; a < 3; ++a)
        v.push_back(o.values[base + a] ? Json(*o.values[base + a]) : Json(nullptr));
      return v;
    };
    if (o.values[0] || o.values[1] || o.values[2]) jo["position"] = vec(0);
    if (o.values[3] || o.values[4] || o.values[5]) jo["half_size"] = vec(3);
    if (o.values[6]) jo["yaw"] = *o.values[6];
    j["objects"].push_back(jo);
  }
  return j.dump(2);
}

}  // namespace cofs
