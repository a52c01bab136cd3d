// The JSON API handlers of `cofs serve` (see api.h): request validation (every error
// names its field), the model calls under the room's lock, and the response JSON.
#include "serve/api.h"

#include <cairo.h>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <initializer_list>
#include <iterator>
#include <memory>
#include <set>
#include <vector>

#include "core/error.h"
#include "core/parse.h"
#include "export/gltf.h"
#include "layout/condition.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"
#include "render/cairo_util.h"
#include "render/render.h"
#include "sample/chunked.h"
#include "sample/outliers.h"
#include "sample/query.h"
#include "sample/session.h"
#include "synth/synth.h"

namespace cofs {

namespace {

constexpr int kMaxDepth = 32;                 // JSON nesting of a request (a scene is 5 deep)
constexpr double kMaxRequestTimeout = 86400;  // seconds: a day

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string type_of(const Json& v) {
  std::string s = v.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

// The fields of one request object: unknown names are refused, each getter checks the
// type and bounds and names the field in its error.
class Fields {
 public:
  Fields(const Json& j, const std::string& where, const std::vector<const char*>& known)
      : j_(j), where_(where) {
    if (!j.is_object()) throw InputError(name("") + "expected a JSON object, got " + type_of(j));
    for (const auto& [k, v] : j.items()) {
      bool ok = false;
      std::string list;
      for (const char* n : known) {
        ok = ok || k == n;
        list += (list.empty() ? "" : ", ") + std::string(n);
      }
      if (!ok) throw InputError(name(k) + "unknown field (known: " + list + ")");
    }
  }
  bool has(const std::string& k) const { return j_.contains(k) && !j_.at(k).is_null(); }
  const Json& at(const std::string& k) const { return j_.at(k); }
  std::string name(const std::string& k) const {
    const std::string p = where_.empty() ? k : (k.empty() ? where_ : where_ + "." + k);
    return p.empty() ? "" : p + ": ";
  }
  std::string path(const std::string& k) const { return where_.empty() ? k : where_ + "." + k; }

  int64_t integer(const std::string& k, int64_t def, int64_t lo, int64_t hi) const {
    if (!has(k)) return def;
    const Json& v = at(k);
    if (!v.is_number_integer())
      throw InputError(name(k) + "expected an integer, got " + type_of(v));
    if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(hi)) {
      throw InputError(name(k) + "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                       "], got " + v.dump());
    }
    const int64_t x = v.get<int64_t>();
    if (x < lo || x > hi) {
      throw InputError(name(k) + "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                       "], got " + v.dump());
    }
    return x;
  }
  uint64_t unsigned_integer(const std::string& k, uint64_t def) const {
    if (!has(k)) return def;
    const Json& v = at(k);
    if (!v.is_number_integer() || (!v.is_number_unsigned() && v.get<int64_t>() < 0)) {
      throw InputError(name(k) + "expected an integer >= 0, got " + type_of(v));
    }
    return v.get<uint64_t>();
  }
  double number(const std::string& k, double def, double lo, double hi) const {
    if (!has(k)) return def;
    const Json& v = at(k);
    if (!v.is_number()) throw InputError(name(k) + "expected a number, got " + type_of(v));
    const double x = v.get<double>();
    if (!std::isfinite(x) || x < lo || x > hi) {
      throw InputError(name(k) + "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                       "], got " + v.dump());
    }
    return x;
  }
  bool boolean(const std::string& k, bool def) const {
    if (!has(k)) return def;
    if (!at(k).is_boolean())
      throw InputError(name(k) + "expected true or false, got " + type_of(at(k)));
    return at(k).get<bool>();
  }
  std::string string(const std::string& k, const std::string& def) const {
    if (!has(k)) return def;
    if (!at(k).is_string()) throw InputError(name(k) + "expected a string, got " + type_of(at(k)));
    return at(k).get<std::string>();
  }
  // A list of names: ["a", "b"] or "a,b".
  std::vector<std::string> strings(const std::string& k,
                                   const std::vector<std::string>& def) const {
    if (!has(k)) return def;
    const Json& v = at(k);
    std::vector<std::string> out;
    if (v.is_string()) {
      std::string s = v.get<std::string>(), item;
      for (size_t i = 0; i <= s.size(); ++i) {
        if (i == s.size() || s[i] == ',') {
          if (!item.empty()) out.push_back(item);
          item.clear();
        } else if (s[i] != ' ') {
          item += s[i];
        }
      }
      return out;
    }
    if (!v.is_array() || v.size() > 16)
      throw InputError(name(k) + "expected a list of names, got " + type_of(v));
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string())
        throw InputError(name(k + "[" + std::to_string(i) + "]") + "expected a string, got " +
                         type_of(v[i]));
      out.push_back(v[i].get<std::string>());
    }
    return out;
  }

 private:
  const Json& j_;
  std::string where_;
};

// A scene JSON object ("format", "version" and "objects" may be left out).
Layout parse_scene(const Json& j, const std::string& field) {
  if (!j.is_object()) throw InputError(field + ": expected a scene JSON object, got " + type_of(j));
  Json d = j;
  if (!d.contains("format")) d["format"] = "cofs-scene";
  if (!d.contains("version")) d["version"] = 1;
  if (!d.contains("objects")) d["objects"] = Json::array();
  return scene_from_json(d.dump(), field);
}

Json scene_json(const Layout& l) {
  return Json::parse(scene_to_json(l, -1));
}

Json object_json(const Object& o) {
  return {{"class", o.label},
          {"position", {o.position.x, o.position.y, o.position.z}},
          {"half_size", {o.half_size.x, o.half_size.y, o.half_size.z}},
          {"yaw", o.yaw}};
}

// A scene to score must fit the model: InputError naming scene.objects otherwise.
void check_scene_size(const Layout& scene, const ModelSession& s) {
  const int max_objects = s.model.meta.config.max_objects;
  if (static_cast<int>(scene.objects.size()) > max_objects) {
    throw InputError("scene.objects: " + std::to_string(scene.objects.size()) +
                     " objects, more than the model's " + std::to_string(max_objects));
  }
}

Json stats_json(const SampleStats& s) {
  return {{"layouts", s.layouts},
          {"objects", s.objects},
          {"retries", s.retries},
          {"unresolved", s.unresolved},
          {"dropped", s.dropped},
          {"redrawn", s.redrawn},
          {"snapped", s.snapped},
          {"tables_added", s.tables_added},
          {"classes_redrawn", s.classes_redrawn},
          {"encoder_runs", s.encoder_runs},
          {"decoder_runs", s.decoder_runs},
          {"seconds", s.seconds}};
}

// The room type of a request: "room_type" or, when absent, the scene's (both must agree).
std::string request_room_type(const Fields& f, const Layout* scene) {
  std::string rt = f.string("room_type", "");
  if (!rt.empty()) {
    try {
      rt = room_type(rt).name;
    } catch (const InputError& e) {
      throw InputError(f.name("room_type") + e.what());
    }
    if (scene && scene->room_type != rt) {
      throw InputError(f.name("room_type") + "'" + rt + "' but the scene is a " + scene->room_type);
    }
    return rt;
  }
  if (scene) return scene->room_type;
  throw InputError(f.name("room_type") + "missing (bedroom, livingroom, diningroom, library)");
}

// The request fields sampling_config reads: generate, complete and outliers take them all.
constexpr const char* kSamplingFields[] = {"seed",
                                           "temperature",
                                           "refresh",
                                           "max_retries",
                                           "guard_orientation",
                                           "guard_rules",
                                           "guard_relations",
                                           "key_piece_first",
                                           "guard_heights",
                                           "exact_retries",
                                           "drop_unresolved",
                                           "guard_chairs",
                                           "snap_yaw_deg"};

// An endpoint's own fields followed by the sampling ones.
std::vector<const char*> with_sampling_fields(std::initializer_list<const char*> own) {
  std::vector<const char*> known(own);
  known.insert(known.end(), std::begin(kSamplingFields), std::end(kSamplingFields));
  return known;
}

SamplingConfig sampling_config(const Fields& f, const Deadline& deadline) {
  SamplingConfig c;
  c.deadline = deadline;
  c.seed = f.unsigned_integer("seed", 1);
  c.temperature = f.number("temperature", 1.0, 1e-3, 10.0);
  const std::string refresh = f.string("refresh", "token");
  try {
    c.refresh = parse_refresh(refresh);
  } catch (const InputError&) {
    throw InputError(f.name("refresh") + "must be token, object or once, got '" + refresh + "'");
  }
  c.max_retries = static_cast<int>(f.integer("max_retries", kDefaultGuardRetries, 0, 100));
  c.guard_orientation = f.boolean("guard_orientation", true);
  c.guard_rules = f.boolean("guard_rules", true);
  c.guard_relations = f.boolean("guard_relations", true);
  c.key_piece_first = f.boolean("key_piece_first", true);
  c.guard_heights = f.boolean("guard_heights", true);
  c.exact_retries = f.boolean("exact_retries", false);
  c.drop_unresolved = f.boolean("drop_unresolved", true);
  // Absent or null: the model's own choice (its checkpoint's guard_chairs).
  if (f.has("guard_chairs")) c.guard_chairs = f.boolean("guard_chairs", false);
  c.snap_yaw_deg = f.number("snap_yaw_deg", kDefaultSnapYawDeg, 0.0, 44.9);
  c.validate();
  return c;
}

// A condition JSON object (condition.h) checked against the room type.
LayoutCondition parse_condition(const Json& j, const std::string& field, const std::string& rt) {
  if (!j.is_object())
    throw InputError(field + ": expected a condition JSON object, got " + type_of(j));
  Json d = j;
  if (!d.contains("room_type")) d["room_type"] = rt;
  LayoutCondition c;
  try {
    c = condition_from_json(d.dump(), field);
  } catch (const InputError& e) {
    const std::string m = e.what();
    if (m.rfind(field, 0) == 0) throw;
    throw InputError(field + ": " + m);
  }
  if (c.room_type != rt)
    throw InputError(field + ".room_type: '" + c.room_type + "' but the request is for " + rt);
  return c;
}

// One partial object ("class", "position", "size" / "half_size", "yaw" / "yaw_deg").
ObjectCondition parse_object_condition(const Json& j, const std::string& field,
                                       const std::string& rt) {
  if (!j.is_object()) throw InputError(field + ": expected an object, got " + type_of(j));
  const LayoutCondition c = parse_condition(Json{{"objects", Json::array({j})}}, field, rt);
  return c.objects.front();
}

std::string json_text(const Json& j) {
  return j.dump(-1, ' ', false, Json::error_handler_t::replace);
}

ApiResponse json_response(const Json& j) {
  ApiResponse r;
  r.body = json_text(j);
  return r;
}

// RGB image -> PNG bytes.
std::string png_bytes(const Image& img) {
  std::unique_ptr<cairo_surface_t, decltype(&cairo_surface_destroy)> surf(
      cairo_image_surface_create(CAIRO_FORMAT_RGB24, img.width, img.height), cairo_surface_destroy);
  if (cairo_surface_status(surf.get()) != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error("png: cairo surface");
  cairo_surface_flush(surf.get());
  unsigned char* data = cairo_image_surface_get_data(surf.get());
  const int stride = cairo_image_surface_get_stride(surf.get());
  for (int y = 0; y < img.height; ++y) {
    auto* row = reinterpret_cast<uint32_t*>(data + static_cast<ptrdiff_t>(y) * stride);
    for (int x = 0; x < img.width; ++x) {
      const uint8_t* p = &img.rgb[(static_cast<size_t>(y) * img.width + x) * 3];
      row[x] = (uint32_t{p[0]} << 16) | (uint32_t{p[1]} << 8) | p[2];
    }
  }
  cairo_surface_mark_dirty(surf.get());
  return cairo_png_bytes(surf.get(), "png");
}

// A file name from a scene id: letters, digits, '-', '_' only.
std::string file_stem(const Layout& l) {
  std::string s;
  for (char c : l.scene_id) {
    if (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') s += c;
  }
  if (s.empty()) s = "layout";
  return s.substr(0, 64);
}

int64_t parse_param_int(const std::map<std::string, std::string>& params, const std::string& k,
                        int64_t def, int64_t lo, int64_t hi) {
  const auto it = params.find(k);
  if (it == params.end() || it->second.empty()) return def;
  const std::string& s = it->second;
  const auto parsed = parse_integer(s);
  if (!parsed) throw InputError(k + ": expected an integer, got '" + s.substr(0, 40) + "'");
  const int64_t v = *parsed;
  if (v < lo || v > hi) {
    throw InputError(k + ": must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "], got " + s);
  }
  return v;
}

}  // namespace

ApiResponse error_response(int status, const std::string& message) {
  ApiResponse r;
  r.status = status;
  r.body = json_text(Json{{"error", message}});
  return r;
}

void ApiLimits::validate() const {
  auto at_least_1 = [](const char* name, int64_t v) {
    if (v < 1) throw InputError(std::string(name) + ": must be >= 1, got " + std::to_string(v));
  };
  at_least_1("max_body", static_cast<int64_t>(max_body));
  at_least_1("max_variants", max_variants);
  at_least_1("max_candidates", max_candidates);
  at_least_1("max_grid", max_grid);
  at_least_1("max_floors", max_floors);
  at_least_1("max_render_size", max_render_size);
  if (!(std::isfinite(request_timeout_s) && request_timeout_s > 0 &&
        request_timeout_s <= kMaxRequestTimeout)) {
    throw InputError(
        fmt::format("request_timeout_s (--request-timeout): must be in (0, {}] s, got {}",
                    kMaxRequestTimeout, request_timeout_s));
  }
}

Api::Api(ModelRegistry& models, ApiLimits limits) : models_(models), limits_(limits) {
  limits_.validate();
}

Json Api::health() const {
  return {{"status", "ok"}, {"service", "cofs serve"}};
}

Json Api::rooms() {
  Json out = Json::array();
  for (const RoomType& rt : all_room_types()) {
    const ModelInfo mi = models_.info(rt.name);
    Json colors = Json::object();
    for (const auto& c : rt.object_types) {
      const auto rgb = class_color(c);
      char hex[8];
      std::snprintf(hex, sizeof hex, "#%02x%02x%02x", rgb[0], rgb[1], rgb[2]);
      colors[c] = hex;
    }
    out.push_back(
        {{"name", rt.name},
         {"colors", colors},
         {"classes", rt.object_types},
         {"min_objects", rt.min_objects},
         {"max_objects", rt.max_objects},
         {"room_side", rt.room_side},
         {"model", {{"available", mi.available}, {"loaded", mi.loaded}, {"path", mi.path}}}});
  }
  return {{"rooms", out}};
}

Json Api::floors(const std::map<std::string, std::string>& params) {
  for (const auto& [k, v] : params) {
    if (k != "room_type" && k != "n" && k != "seed")
      throw InputError(k + ": unknown parameter (known: room_type, n, seed)");
  }
  const auto it = params.find("room_type");
  if (it == params.end())
    throw InputError("room_type: missing (bedroom, livingroom, diningroom, library)");
  const RoomType* rt = nullptr;
  try {
    rt = &room_type(it->second);
  } catch (const InputError& e) {
    throw InputError(std::string("room_type: ") + e.what());
  }
  const int n = static_cast<int>(parse_param_int(params, "n", 8, 1, limits_.max_floors));
  const int64_t seed = parse_param_int(params, "seed", 1, 0, int64_t{1} << 40);
  Json floors = Json::array();
  for (int i = 0; i < n; ++i) {
    Layout l = synth_room(*rt, static_cast<uint64_t>(seed), static_cast<uint64_t>(i));
    l.objects.clear();
    floors.push_back(scene_json(l));
  }
  return {{"room_type", rt->name}, {"seed", seed}, {"floors", floors}};
}

Json Api::generate(const Json& req, const Deadline& deadline) {
  const Fields f(
      req, "",
      with_sampling_fields({"room_type", "floor", "scene", "n", "n_objects", "condition"}));
  if (f.has("floor") == f.has("scene"))
    throw InputError("floor: give a floor plan as \"floor\" or \"scene\" (one of them)");
  Layout base;
  if (f.has("scene")) {
    base = parse_scene(f.at("scene"), "scene");
  } else {
    const std::string rt0 = request_room_type(f, nullptr);
    base = parse_scene(Json{{"room_type", rt0}, {"floor", f.at("floor")}}, "floor");
  }
  if (base.floor.empty()) throw InputError("floor: the floor plan is empty");
  const std::string rt = request_room_type(f, &base);
  const int n = static_cast<int>(f.integer("n", 4, 1, limits_.max_variants));
  const SamplingConfig cfg = sampling_config(f, deadline);
  LayoutCondition cond;
  if (f.has("condition")) cond = parse_condition(f.at("condition"), "condition", rt);
  const auto t0 = std::chrono::steady_clock::now();
  Json layouts = Json::array();
  SampleStats st;
  models_.with_model(rt, deadline, [&](ModelSession& s) {
    const int max_objects = s.model.meta.config.max_objects;
    SampleRequest r;
    r.floor = base.floor;
    r.n_objects = static_cast<int>(f.integer("n_objects", cond.n_objects, 0, max_objects));
    r.condition = cond;
    if (r.n_objects > 0 && r.n_objects < static_cast<int>(cond.objects.size())) {
      throw InputError("n_objects: " + std::to_string(r.n_objects) +
                       " is fewer than the condition's " + std::to_string(cond.objects.size()) +
                       " objects");
    }
    const ChunkedSample cs =
        sample_in_chunks(*s.sampler, std::vector<SampleRequest>(static_cast<size_t>(n), r), cfg);
    st = cs.stats;
    const std::vector<Layout>& out = cs.layouts;
    for (size_t i = 0; i < out.size(); ++i) {
      Layout l = out[i];
      l.room_type = rt;
      l.floor.centroid = base.floor.centroid;
      l.scene_id = (base.scene_id.empty() ? std::string("generated") : base.scene_id) + "-s" +
                   std::to_string(cfg.seed) + "-" + std::to_string(i);
      layouts.push_back(scene_json(l));
    }
  });
  return {{"layouts", layouts}, {"stats", stats_json(st)}, {"seconds", seconds_since(t0)}};
}

Json Api::complete(const Json& req, const Deadline& deadline) {
  const Fields f(req, "",
                 with_sampling_fields({"room_type", "scene", "resample", "condition", "add", "n"}));
  if (!f.has("scene")) throw InputError("scene: missing");
  const Layout scene = parse_scene(f.at("scene"), "scene");
  if (scene.floor.empty()) throw InputError("scene.floor: the floor plan is empty");
  const std::string rt = request_room_type(f, &scene);
  ResampleRequest rr;
  rr.n = static_cast<int>(f.integer("n", 1, 1, limits_.max_variants));
  rr.add_free = static_cast<int>(f.integer("add", 0, 0, 64));
  if (f.has("resample")) {
    const Json& list = f.at("resample");
    if (!list.is_array() || list.size() > 64)
      throw InputError("resample: expected a list of {index, lock}");
    std::set<int64_t> seen;
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string where = "resample[" + std::to_string(i) + "]";
      const Fields e(list[i], where, {"index", "lock"});
      if (!e.has("index")) throw InputError(where + ".index: missing");
      const int64_t idx = e.integer("index", 0, 0, static_cast<int64_t>(scene.objects.size()) - 1);
      if (!seen.insert(idx).second)
        throw InputError(where + ".index: object " + std::to_string(idx) + " listed twice");
      rr.edits.push_back(
          {static_cast<int>(idx), free_tokens_of_locks(e.strings("lock", {}), e.path("lock"))});
    }
  }
  if (f.has("condition")) rr.add = parse_condition(f.at("condition"), "condition", rt).objects;
  if (rr.edits.empty() && rr.add.empty() && rr.add_free == 0) {
    throw InputError("resample: nothing to do (give resample, condition or add)");
  }
  const SamplingConfig cfg = sampling_config(f, deadline);
  const auto t0 = std::chrono::steady_clock::now();
  Json layouts = Json::array();
  SampleStats st;
  models_.with_model(rt, deadline, [&](ModelSession& s) {
    for (const auto& l : resample_objects(*s.sampler, scene, rr, cfg, &st))
      layouts.push_back(scene_json(l));
  });
  return {{"layouts", layouts}, {"stats", stats_json(st)}, {"seconds", seconds_since(t0)}};
}

Json Api::query(const Json& req, const Deadline& deadline) {
  const Fields f(req, "", {"room_type", "scene", "object", "top", "heatmap"});
  if (!f.has("scene")) throw InputError("scene: missing");
  const Layout scene = parse_scene(f.at("scene"), "scene");
  if (scene.floor.empty()) throw InputError("scene.floor: the floor plan is empty");
  const std::string rt = request_room_type(f, &scene);
  const ObjectCondition q =
      f.has("object") ? parse_object_condition(f.at("object"), "object", rt) : ObjectCondition{};
  const int top = static_cast<int>(f.integer("top", 1000, 1, 1000));
  std::optional<HeatmapOptions> hm;
  if (f.has("heatmap")) {
    const Fields h(f.at("heatmap"), "heatmap", {"grid", "chunk"});
    hm = HeatmapOptions{};
    hm->deadline = deadline;
    hm->grid = static_cast<int>(h.integer("grid", 16, 4, limits_.max_grid));
    hm->chunk = static_cast<int>(h.integer("chunk", 256, 1, 4096));
  }
  const auto t0 = std::chrono::steady_clock::now();
  Json out;
  models_.with_model(rt, deadline, [&](ModelSession& s) {
    const auto probs = query_classes(*s.sampler, scene, q);
    Json jc = Json::array();
    for (size_t i = 0; i < probs.size() && static_cast<int>(i) < top; ++i) {
      jc.push_back({{"class", probs[i].label}, {"probability", probs[i].probability}});
    }
    out["classes"] = jc;
    if (!hm) return;
    HeatmapGrid g;
    try {
      g = class_heatmap(*s.sampler, scene, q, *hm);
    } catch (const InputError& e) {
      throw InputError(std::string("heatmap: ") + e.what());
    }
    Json cells = Json::array();
    for (const auto& c : g.cells) {
      Json p = Json::array();
      for (double v : c.p) p.push_back(std::round(v * 1e4) / 1e4);
      cells.push_back({{"x", c.x}, {"z", c.z}, {"argmax", c.argmax}, {"p", p}});
    }
    out["heatmap"] = {{"cell", g.cell}, {"nx", g.nx},
                      {"nz", g.nz},     {"x0", g.x0},
                      {"z0", g.z0},     {"classes", g.classes},
                      {"cells", cells}, {"out_of_range", g.out_of_range}};
  });
  out["seconds"] = seconds_since(t0);
  return out;
}

Json Api::outliers(const Json& req, const Deadline& deadline) {
  const Fields f(
      req, "", with_sampling_fields({"room_type", "scene", "fix", "fix_attributes", "candidates"}));
  if (!f.has("scene")) throw InputError("scene: missing");
  const Layout scene = parse_scene(f.at("scene"), "scene");
  if (scene.floor.empty()) throw InputError("scene.floor: the floor plan is empty");
  if (scene.objects.empty()) throw InputError("scene.objects: the scene has no objects");
  const std::string rt = request_room_type(f, &scene);
  const bool fix = f.boolean("fix", false);
  const TokenMask free = token_mask_of(f.strings("fix_attributes", {"all"}), "fix_attributes");
  if (std::none_of(free.begin(), free.end(), [](bool b) { return b; })) {
    throw InputError("fix_attributes: give at least one of class, position, size, yaw, all");
  }
  const int candidates = static_cast<int>(f.integer("candidates", 8, 1, limits_.max_candidates));
  const SamplingConfig cfg = sampling_config(f, deadline);
  static const char* const kTokenNames[8] = {"class", "tx", "ty", "tz", "sx", "sy", "sz", "yaw"};
  auto score_json = [&](const ObjectScore& s, const Layout& l) {
    Json t = Json::object();
    for (size_t r = 0; r < 8; ++r) t[kTokenNames[r]] = s.token_log_likelihood[r];
    const auto g = score_groups(s);
    return Json{{"index", s.index},
                {"class", l.objects[static_cast<size_t>(s.index)].label},
                {"log_likelihood", s.log_likelihood},
                {"groups", {{"class", g[0]}, {"position", g[1]}, {"size", g[2]}, {"yaw", g[3]}}},
                {"tokens", t}};
  };
  const auto t0 = std::chrono::steady_clock::now();
  Json out;
  models_.with_model(rt, deadline, [&](ModelSession& s) {
    check_scene_size(scene, s);
    const std::vector<ObjectScore> ranked = rank_scores(s.sampler->object_scores(scene));
    Json js = Json::array();
    for (const auto& sc : ranked) js.push_back(score_json(sc, scene));
    out["objects"] = js;
    out["worst"] = ranked.front().index;
    if (!fix) return;
    const OutlierFix fx = fix_worst_object(*s.sampler, scene, ranked, free, candidates, cfg);
    Json after = Json::array();
    for (const auto& sc : fx.ranked_after) after.push_back(score_json(sc, fx.fixed));
    Json b = object_json(fx.before), a = object_json(fx.after);
    b["log_likelihood"] = fx.before_log_likelihood;
    a["log_likelihood"] = fx.after_log_likelihood;
    a["rank"] = fx.after_rank;
    out["fix"] = {{"index", fx.index},
                  {"before", b},
                  {"after", a},
                  {"scene_log_likelihood_before", fx.scene_before},
                  {"scene_log_likelihood_after", fx.scene_after},
                  {"candidates", candidates},
                  {"objects_after", after},
                  {"layout", scene_json(fx.fixed)},
                  {"stats", stats_json(fx.stats)}};
  });
  out["seconds"] = seconds_since(t0);
  return out;
}

Json Api::score(const Json& req, const Deadline& deadline) {
  const Fields f(req, "", {"room_type", "scene"});
  if (!f.has("scene")) throw InputError("scene: missing");
  const Layout scene = parse_scene(f.at("scene"), "scene");
  if (scene.floor.empty()) throw InputError("scene.floor: the floor plan is empty");
  if (scene.objects.empty()) throw InputError("scene.objects: the scene has no objects");
  const std::string rt = request_room_type(f, &scene);
  const auto t0 = std::chrono::steady_clock::now();
  Json out;
  models_.with_model(rt, deadline, [&](ModelSession& s) {
    check_scene_size(scene, s);
    const auto [nll, tokens] = s.sampler->layout_nll(scene);
    out = {{"nll", nll},
           {"tokens", tokens},
           {"nll_per_token", nll / static_cast<double>(std::max<int64_t>(1, tokens))},
           {"objects", scene.objects.size()}};
  });
  out["seconds"] = seconds_since(t0);
  return out;
}

ApiResponse Api::render(const Json& req) {
  const Fields f(req, "", {"scene", "format", "size", "labels", "legend"});
  if (!f.has("scene")) throw InputError("scene: missing");
  const Layout scene = parse_scene(f.at("scene"), "scene");
  RenderOptions ro;
  ro.size = static_cast<int>(f.integer("size", 768, kMinRenderSize, limits_.max_render_size));
  ro.labels = f.boolean("labels", true);
  ro.legend = f.boolean("legend", false);
  const std::string format = f.string("format", "png");
  ApiResponse r;
  r.filename = file_stem(scene) + "." + format;
  if (format == "svg") {
    r.body = render_svg_string(scene, ro);
    r.content_type = "image/svg+xml";
  } else if (format == "png") {
    r.body = png_bytes(render_image(scene, ro));
    r.content_type = "image/png";
  } else {
    throw InputError("format: must be png or svg, got '" + format + "'");
  }
  return r;
}

ApiResponse Api::export_scene(const Json& req) {
  const Fields f(req, "", {"scene", "format"});
  if (!f.has("scene")) throw InputError("scene: missing");
  const Layout scene = parse_scene(f.at("scene"), "scene");
  const std::string format = f.string("format", "json");
  ApiResponse r;
  r.filename = file_stem(scene) + "." + format;
  if (format == "json") {
    r.body = scene_to_json(scene);
  } else if (format == "glb") {
    r.body = glb_bytes(scene);
    r.content_type = "model/gltf-binary";
  } else {
    throw InputError("format: must be json or glb, got '" + format + "'");
  }
  return r;
}

bool Api::is_api_path(const std::string& path) {
  return path == "/health" || path.rfind("/api/", 0) == 0;
}

ApiResponse Api::handle(const std::string& method, const std::string& path, const std::string& body,
                        const std::map<std::string, std::string>& params) {
  using JsonHandler = Json (Api::*)(const Json&, const Deadline&);
  using RawHandler = ApiResponse (Api::*)(const Json&);
  static const std::map<std::string, JsonHandler> json_posts = {{"/api/generate", &Api::generate},
                                                                {"/api/complete", &Api::complete},
                                                                {"/api/query", &Api::query},
                                                                {"/api/outliers", &Api::outliers},
                                                                {"/api/score", &Api::score}};
  static const std::map<std::string, RawHandler> raw_posts = {{"/api/render", &Api::render},
                                                              {"/api/export", &Api::export_scene}};
  try {
    const bool get = method == "GET" || method == "HEAD";
    if (path == "/health" || path == "/api/rooms" || path == "/api/floors") {
      if (!get) throw HttpError(405, method + " " + path + ": use GET");
      if (path == "/health") return json_response(health());
      if (path == "/api/rooms") return json_response(rooms());
      return json_response(floors(params));
    }
    const auto jp = json_posts.find(path);
    const auto rp = raw_posts.find(path);
    if (jp == json_posts.end() && rp == raw_posts.end())
      throw HttpError(404, "no route " + method + " " + path);
    if (method != "POST") throw HttpError(405, method + " " + path + ": use POST");
    if (body.size() > limits_.max_body) {
      throw HttpError(413, "body: " + std::to_string(body.size()) +
                               " bytes, more than the limit of " +
                               std::to_string(limits_.max_body));
    }
    Json doc;
    try {
      const Json::parser_callback_t limit_depth = [](int depth, Json::parse_event_t, Json&) {
        if (depth > kMaxDepth)
          throw InputError("nested deeper than " + std::to_string(kMaxDepth) + " levels");
        return true;
      };
      doc = Json::parse(body, limit_depth);
    } catch (const Json::exception& e) {
      std::string msg = e.what();
      const auto close = msg.find("] ");
      if (msg.rfind("[json.exception", 0) == 0 && close != std::string::npos)
        msg = msg.substr(close + 2);
      throw InputError("body: not valid JSON: " + msg);
    } catch (const InputError& e) {
      throw InputError(std::string("body: not valid JSON: ") + e.what());
    }
    if (!doc.is_object()) throw InputError("body: expected a JSON object, got " + type_of(doc));
    // From here on the request is model work: its deadline starts now (parsing is cheap).
    if (jp != json_posts.end())
      return json_response((this->*(jp->second))(doc, Deadline::after(limits_.request_timeout_s)));
    return (this->*(rp->second))(doc);
  } catch (const HttpError& e) {
    return error_response(e.status(), e.what());
  } catch (const InputError& e) {
    return error_response(400, e.what());
  } catch (const DeadlineExceeded& e) {
    spdlog::warn("{} {}: timed out: {}", method, path, e.what());
    ApiResponse r;
    r.status = 503;
    r.body = json_text(
        Json{{"error", fmt::format("request timed out: the model work {} "
                                   "(--request-timeout); try again, or ask for less (fewer "
                                   "variants or retries, a smaller heatmap)",
                                   e.what())},
             {"timeout_s", e.limit_s()},
             {"during", e.during()}});
    return r;
  } catch (const std::exception& e) {
    spdlog::error("{} {}: {}", method, path, e.what());
    return error_response(500, std::string("internal error: ") + e.what());
  } catch (...) {
    spdlog::error("{} {}: unknown exception", method, path);
    return error_response(500, "internal error");
  }
}

}  // namespace cofs
