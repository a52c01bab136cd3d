// Scene JSON reader and writer (docs/scene-json.md). The reader trusts nothing: every
// field is checked for presence, type, finiteness and range, and each error names the
// file and the JSON path of the field ("objects[3].half_size[1]") with the bad value.
// The writer emits the shortest number text that reads back to the identical float or
// double, so write -> read is exact.
#include "layout/scene_json.h"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include <charconv>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/file_io.h"
#include "layout/boost_geometry.h"
#include "layout/room_type.h"

namespace cofs {

namespace {

using json = nlohmann::json;

constexpr int kVersion = 1;
constexpr const char* kFormat = "cofs-scene";
// Limits that keep a hostile file from costing minutes (the simplicity check of a ring
// is quadratic in its points). Far above any real room.
constexpr size_t kMaxRingPoints = 4096;
constexpr size_t kMaxPolygons = 256;
constexpr size_t kMaxHoles = 256;
constexpr size_t kMaxObjects = 4096;
constexpr double kMaxCoordinate = 1e5;  // metres, |x| for positions, points, centroid
constexpr double kMaxHalfSize = 1e3;    // metres
constexpr int kMaxDepth = 32;           // JSON nesting

// Short text of a JSON value for error messages.
std::string show(const json& j) {
  std::string s = j.dump(-1, ' ', false, json::error_handler_t::replace);
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return std::string(j.type_name()) + " " + s;
}

std::string num_text(double v) {
  return fmt::format("{}", v);
}

class Reader {
 public:
  explicit Reader(std::string where) : where_(std::move(where)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    throw InputError(where_ + ": " + path + ": " + what);
  }

  const json& member(const json& obj, const std::string& path, const char* key) const {
    const auto it = obj.find(key);
    if (it == obj.end()) fail(path.empty() ? key : path + "." + key, "missing");
    return *it;
  }

  const json& array(const json& j, const std::string& path, size_t min_size,
                    size_t max_size) const {
    if (!j.is_array()) fail(path, "must be an array, got " + show(j));
    if (j.size() < min_size) {
      fail(path, "must have at least " + std::to_string(min_size) + " elements, got " +
                     std::to_string(j.size()));
    }
    if (j.size() > max_size) {
      fail(path, "must have at most " + std::to_string(max_size) + " elements, got " +
                     std::to_string(j.size()));
    }
    return j;
  }

  std::string string(const json& j, const std::string& path) const {
    if (!j.is_string()) fail(path, "must be a string, got " + show(j));
    return j.get<std::string>();
  }

  double number(const json& j, const std::string& path, double max_abs) const {
    if (!j.is_number()) fail(path, "must be a number, got " + show(j));
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(path, "must be finite, got " + num_text(v));
    if (std::abs(v) > max_abs)
      fail(path, "must be within +-" + num_text(max_abs) + ", got " + num_text(v));
    return v;
  }

  std::array<float, 3> vec3(const json& j, const std::string& path, double max_abs) const {
    array(j, path, 3, 3);
    std::array<float, 3> out{};
    for (size_t i = 0; i < 3; ++i)
      out[i] = static_cast<float>(number(j[i], path + "[" + std::to_string(i) + "]", max_abs));
    return out;
  }

  std::vector<Vec2> ring(const json& j, const std::string& path) const {
    array(j, path, 3, kMaxRingPoints);
    std::vector<Vec2> pts;
    pts.reserve(j.size());
    for (size_t i = 0; i < j.size(); ++i) {
      const std::string pp = path + "[" + std::to_string(i) + "]";
      array(j[i], pp, 2, 2);
      pts.push_back({number(j[i][0], pp + "[0]", kMaxCoordinate),
                     number(j[i][1], pp + "[1]", kMaxCoordinate)});
    }
    return pts;
  }

  // A validated simple ring (counter-clockwise, cleaned) via FloorPlan::from_points.
  std::vector<Vec2> simple_ring(const std::vector<Vec2>& pts, const std::string& path) const {
    try {
      return FloorPlan::from_points(pts).polygons.at(0).outer;
    } catch (const InputError& e) {
      std::string msg = e.what();
      const std::string prefix = "floor plan: ";
      if (msg.rfind(prefix, 0) == 0) msg = msg.substr(prefix.size());
      fail(path, msg);
    }
  }

 private:
  std::string where_;
};

FloorPlan read_floor(const Reader& r, const json& j) {
  if (!j.is_object()) r.fail("floor", "must be an object, got " + show(j));
  FloorPlan floor;
  if (j.contains("centroid")) {
    const auto c = r.vec3(j["centroid"], "floor.centroid", kMaxCoordinate);
    floor.centroid = {c[0], c[1], c[2]};
  }
  const json& polys = r.array(r.member(j, "floor", "polygons"), "floor.polygons", 1, kMaxPolygons);
  const json* holes = nullptr;
  if (j.contains("holes")) {
    holes = &r.array(j["holes"], "floor.holes", polys.size(), polys.size());
  }
  for (size_t i = 0; i < polys.size(); ++i) {
    const std::string path = "floor.polygons[" + std::to_string(i) + "]";
    Polygon poly;
    poly.outer = r.simple_ring(r.ring(polys[i], path), path);
    if (holes) {
      const std::string hp = "floor.holes[" + std::to_string(i) + "]";
      const json& hs = r.array((*holes)[i], hp, 0, kMaxHoles);
      for (size_t k = 0; k < hs.size(); ++k) {
        const std::string kp = hp + "[" + std::to_string(k) + "]";
        std::vector<Vec2> h = r.simple_ring(r.ring(hs[k], kp), kp);
        std::reverse(h.begin(), h.end());  // holes are clockwise
        poly.holes.push_back(std::move(h));
      }
      std::string why;
      if (!boost::geometry::is_valid(bgx::to_poly(poly), why)) {
        r.fail(hp, "holes must lie inside polygon " + std::to_string(i) +
                       " without crossing it or each other (" + why + ")");
      }
    }
    floor.polygons.push_back(std::move(poly));
  }
  if (floor.polygons.size() > 1) {
    std::string why;
    if (!boost::geometry::is_valid(bgx::to_multi(floor), why)) {
      r.fail("floor.polygons", "polygons must not overlap (" + why + ")");
    }
  }
  return floor;
}

Object read_object(const Reader& r, const json& j, const std::string& path, const RoomType& rt) {
  if (!j.is_object()) r.fail(path, "must be an object, got " + show(j));
  Object o;
  o.label = r.string(r.member(j, path, "class"), path + ".class");
  if (rt.class_index(o.label) < 0) {
    std::string known;
    for (const auto& c : rt.object_types) known += (known.empty() ? "" : ", ") + c;
    r.fail(path + ".class",
           "unknown class '" + o.label + "' for room type " + rt.name + " (known: " + known + ")");
  }
  const auto p = r.vec3(r.member(j, path, "position"), path + ".position", kMaxCoordinate);
  o.position = {p[0], p[1], p[2]};
  const std::string hp = path + ".half_size";
  const json& hs = r.array(r.member(j, path, "half_size"), hp, 3, 3);
  float h[3];
  for (size_t i = 0; i < 3; ++i) {
    const std::string ip = hp + "[" + std::to_string(i) + "]";
    const double v = r.number(hs[i], ip, kMaxHalfSize);
    h[i] = static_cast<float>(v);
    if (!(h[i] > 0.0f)) r.fail(ip, "must be > 0, got " + num_text(v));
  }
  o.half_size = {h[0], h[1], h[2]};
  // Any finite yaw is accepted; one outside [-pi, pi] (pi as a float) is wrapped into it.
  // In-range values are kept bit for bit.
  const float yaw = static_cast<float>(r.number(r.member(j, path, "yaw"), path + ".yaw", 1e6));
  constexpr float kPiF = static_cast<float>(M_PI);
  o.yaw = (yaw >= -kPiF && yaw <= kPiF) ? yaw : wrap_angle(yaw);
  return o;
}

// Shortest text that reads back (as a double, then cast) to exactly `f`.
std::string float_text(float f) {
  if (f == 0.0f && std::signbit(f)) return "-0.0";  // "-0" would read back as the integer 0
  std::string s = fmt::format("{}", f);
  double d = 0.0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), d);
  if (res.ec != std::errc() || static_cast<float>(d) != f)
    s = fmt::format("{}", static_cast<double>(f));
  return s;
}

std::string double_text(double v) {
  if (v == 0.0 && std::signbit(v)) return "-0.0";
  return fmt::format("{}", v);
}

std::string quote(const std::string& s) {
  return json(s).dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace

std::string scene_to_json(const Layout& layout, int indent) {
  validate_layout(layout);
  const bool pretty = indent >= 0;
  const std::string nl = pretty ? "\n" : "";
  const std::string sp = pretty ? " " : "";
  auto ind = [&](int level) {
    return pretty ? std::string(static_cast<size_t>(indent * level), ' ') : "";
  };
  auto kv = [&](const char* key) { return quote(key) + ":" + sp; };
  auto point = [&](const Vec2& p) {
    return "[" + double_text(p.x) + "," + sp + double_text(p.z) + "]";
  };
  auto ring = [&](const std::vector<Vec2>& r) {
    std::string s = "[";
    for (size_t i = 0; i < r.size(); ++i) s += (i ? "," + sp : "") + point(r[i]);
    return s + "]";
  };
  auto vec3 = [&](const Vec3& v) {
    return "[" + float_text(v.x) + "," + sp + float_text(v.y) + "," + sp + float_text(v.z) + "]";
  };

  std::string s = "{" + nl;
  s += ind(1) + kv("format") + quote(kFormat) + "," + nl;
  s += ind(1) + kv("version") + std::to_string(kVersion) + "," + nl;
  s += ind(1) + kv("units") + quote("m") + "," + nl;
  s += ind(1) + kv("up") + quote("+y") + "," + nl;
  s += ind(1) + kv("room_type") + quote(layout.room_type) + "," + nl;
  s += ind(1) + kv("scene_id") + quote(layout.scene_id) + "," + nl;
  s += ind(1) + kv("floor") + "{" + nl;
  s += ind(2) + kv("centroid") + vec3(layout.floor.centroid) + "," + nl;
  s += ind(2) + kv("polygons") + "[" + nl;
  bool any_holes = false;
  for (size_t i = 0; i < layout.floor.polygons.size(); ++i) {
    const Polygon& p = layout.floor.polygons[i];
    any_holes = any_holes || !p.holes.empty();
    s += ind(3) + ring(p.outer) + (i + 1 < layout.floor.polygons.size() ? "," : "") + nl;
  }
  s += ind(2) + "]";
  if (any_holes) {
    s += "," + nl + ind(2) + kv("holes") + "[" + nl;
    for (size_t i = 0; i < layout.floor.polygons.size(); ++i) {
      const Polygon& p = layout.floor.polygons[i];
      s += ind(3) + "[";
      for (size_t k = 0; k < p.holes.size(); ++k) s += (k ? "," + sp : "") + ring(p.holes[k]);
      s += std::string("]") + (i + 1 < layout.floor.polygons.size() ? "," : "") + nl;
    }
    s += ind(2) + "]";
  }
  s += nl + ind(1) + "}," + nl;
  s += ind(1) + kv("objects") + "[";
  for (size_t i = 0; i < layout.objects.size(); ++i) {
    const Object& o = layout.objects[i];
    s += (i ? "," : "") + nl + ind(2) + "{" + kv("class") + quote(o.label) + "," + sp +
         kv("position") + vec3(o.position) + "," + sp + kv("half_size") + vec3(o.half_size) + "," +
         sp + kv("yaw") + float_text(o.yaw) + "}";
  }
  s += (layout.objects.empty() ? "" : nl + ind(1)) + "]" + nl + "}";
  return s;
}

Layout scene_from_json(std::string_view text, const std::string& where) {
  const Reader r(where);
  json doc;
  try {
    // Bounded nesting: the document is 5 levels deep; a hostile one could be 10^6 deep,
    // and printing or destroying such a value recurses.
    const json::parser_callback_t limit_depth = [&](int depth, json::parse_event_t, json&) {
      if (depth > kMaxDepth) {
        throw InputError(where + ": not valid JSON: nested deeper than " +
                         std::to_string(kMaxDepth) + " levels");
      }
      return true;
    };
    doc = json::parse(text.begin(), text.end(), limit_depth);
  } catch (const json::exception& e) {  // parse_error, or out_of_range for 1e400
    std::string msg = e.what();
    const auto close = msg.find("] ");
    if (msg.rfind("[json.exception", 0) == 0 && close != std::string::npos)
      msg = msg.substr(close + 2);
    throw InputError(where + ": not valid JSON: " + msg);
  }
  if (!doc.is_object())
    throw InputError(where + ": the document must be a JSON object, got " + show(doc));

  const std::string format = r.string(r.member(doc, "", "format"), "format");
  if (format != kFormat)
    r.fail("format", "must be \"" + std::string(kFormat) + "\", got " + quote(format));
  const json& version = r.member(doc, "", "version");
  if (!version.is_number_integer())
    r.fail("version", "must be the integer " + std::to_string(kVersion) + ", got " + show(version));
  if (version.get<int64_t>() != kVersion) {
    r.fail("version", "unsupported version " + version.dump() + " (this build reads version " +
                          std::to_string(kVersion) + ")");
  }
  if (doc.contains("units")) {
    const std::string u = r.string(doc["units"], "units");
    if (u != "m") r.fail("units", "must be \"m\" (metres), got " + quote(u));
  }
  if (doc.contains("up")) {
    const std::string u = r.string(doc["up"], "up");
    if (u != "+y") r.fail("up", "must be \"+y\", got " + quote(u));
  }

  Layout layout;
  const std::string rt_name = r.string(r.member(doc, "", "room_type"), "room_type");
  const RoomType* rt = nullptr;
  try {
    rt = &room_type(rt_name);
  } catch (const InputError& e) {
    r.fail("room_type", e.what());
  }
  layout.room_type = rt->name;
  if (doc.contains("scene_id")) layout.scene_id = r.string(doc["scene_id"], "scene_id");
  layout.floor = read_floor(r, r.member(doc, "", "floor"));

  const json& objects = r.array(r.member(doc, "", "objects"), "objects", 0, kMaxObjects);
  layout.objects.reserve(objects.size());
  for (size_t i = 0; i < objects.size(); ++i) {
    layout.objects.push_back(read_object(r, objects[i], "objects[" + std::to_string(i) + "]", *rt));
  }
  try {
    validate_layout(layout);
  } catch (const InputError& e) {
    rethrow_with_context(where, e);
  }
  return layout;
}

Layout read_scene_json(const std::filesystem::path& path) {
  return scene_from_json(read_file(path), path.string());
}

void write_scene_json(const std::filesystem::path& path, const Layout& layout) {
  write_file_atomic(path, scene_to_json(layout) + "\n");
}

}  // namespace cofs
