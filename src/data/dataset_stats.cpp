// dataset_stats.txt: ATISS's JSON of dataset statistics, and attribute normalisation.
//
// The keys and their types are those ATISS's scripts/preprocess_data.py writes with
// json.dump: bounds_translations (6 floats), bounds_sizes (6), bounds_angles (2),
// class_labels, object_types (lists of strings), class_frequencies (label -> float),
// class_order (label -> int rank), count_furniture (label -> int, ordered by
// descending count). cofs adds room_type and object_counts, optional on read so that
// files from ATISS itself are accepted.
#include "data/dataset_stats.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>

#include "core/error.h"
#include "core/file_io.h"

namespace cofs {

// ---------------------------------------------------------------- AttrBounds

float AttrBounds::normalize(int attr, float value) const {
  const float l = lo[static_cast<size_t>(attr)], h = hi[static_cast<size_t>(attr)];
  if (!(h > l)) return 0.0f;  // degenerate range: every value is the midpoint
  const float v = std::min(std::max(value, l), h);
  return std::min(1.0f, std::max(-1.0f, 2.0f * (v - l) / (h - l) - 1.0f));
}

float AttrBounds::denormalize(int attr, float unit) const {
  const float l = lo[static_cast<size_t>(attr)], h = hi[static_cast<size_t>(attr)];
  const float u = std::min(std::max(unit, -1.0f), 1.0f);
  return l + (u + 1.0f) * 0.5f * (h - l);
}

bool AttrBounds::contains(int attr, float value, float tol) const {
  return value >= lo[static_cast<size_t>(attr)] - tol &&
         value <= hi[static_cast<size_t>(attr)] + tol;
}

// ---------------------------------------------------------------- DatasetStats

AttrBounds DatasetStats::bounds() const {
  AttrBounds b;
  for (int k = 0; k < 3; ++k) {
    b.lo[static_cast<size_t>(kTx + k)] = bounds_translations[static_cast<size_t>(k)];
    b.hi[static_cast<size_t>(kTx + k)] = bounds_translations[static_cast<size_t>(k + 3)];
    b.lo[static_cast<size_t>(kSx + k)] = bounds_sizes[static_cast<size_t>(k)];
    b.hi[static_cast<size_t>(kSx + k)] = bounds_sizes[static_cast<size_t>(k + 3)];
  }
  b.lo[kYaw] = bounds_angles[0];
  b.hi[kYaw] = bounds_angles[1];
  return b;
}

int DatasetStats::class_index(std::string_view label) const {
  const auto it = std::find(class_labels.begin(), class_labels.end(), label);
  return it == class_labels.end() ? -1 : static_cast<int>(it - class_labels.begin());
}

DatasetStats DatasetStats::compute(const std::vector<Layout>& rooms,
                                   const std::vector<std::string>& object_types,
                                   const std::string& room_type) {
  DatasetStats s;
  s.room_type = room_type;
  s.object_types = object_types;
  std::sort(s.object_types.begin(), s.object_types.end());
  s.class_labels = s.object_types;
  s.class_labels.push_back("start");
  s.class_labels.push_back("end");
  for (const auto& t : s.object_types) s.count_furniture[t] = 0;

  constexpr float kInf = std::numeric_limits<float>::infinity();
  AttrBounds b;
  b.lo.fill(kInf);
  b.hi.fill(-kInf);
  int64_t total = 0;
  for (size_t r = 0; r < rooms.size(); ++r) {
    const Layout& room = rooms[r];
    const size_t n = room.objects.size();
    if (s.object_counts.size() <= n) s.object_counts.resize(n + 1, 0);
    ++s.object_counts[n];
    for (size_t i = 0; i < n; ++i) {
      const Object& o = room.objects[i];
      const auto it = s.count_furniture.find(o.label);
      if (it == s.count_furniture.end()) {
        throw InputError("room " + std::to_string(r) +
                         (room.scene_id.empty() ? "" : " (" + room.scene_id + ")") + ": object " +
                         std::to_string(i) + " has the unknown class '" + o.label + "'");
      }
      ++it->second;
      ++total;
      const auto v = attr_values(o);
      for (int k = 0; k < kNumAttrs; ++k) {
        if (!std::isfinite(v[static_cast<size_t>(k)])) {
          throw InputError("room " + std::to_string(r) + ": object " + std::to_string(i) + ": " +
                           attr_name(k) + " is not finite");
        }
        b.lo[static_cast<size_t>(k)] =
            std::min(b.lo[static_cast<size_t>(k)], v[static_cast<size_t>(k)]);
        b.hi[static_cast<size_t>(k)] =
            std::max(b.hi[static_cast<size_t>(k)], v[static_cast<size_t>(k)]);
      }
    }
  }
  if (total == 0)
    throw InputError("dataset statistics: no objects in " + std::to_string(rooms.size()) +
                     " rooms");
  for (int k = 0; k < 3; ++k) {
    s.bounds_translations[static_cast<size_t>(k)] = b.lo[static_cast<size_t>(kTx + k)];
    s.bounds_translations[static_cast<size_t>(k + 3)] = b.hi[static_cast<size_t>(kTx + k)];
    s.bounds_sizes[static_cast<size_t>(k)] = b.lo[static_cast<size_t>(kSx + k)];
    s.bounds_sizes[static_cast<size_t>(k + 3)] = b.hi[static_cast<size_t>(kSx + k)];
  }
  s.bounds_angles = {b.lo[kYaw], b.hi[kYaw]};

  // Rank by descending count, ties by name (ATISS: Counter order sorted by -count).
  std::vector<std::pair<std::string, int>> ranked(s.count_furniture.begin(),
                                                  s.count_furniture.end());
  std::stable_sort(ranked.begin(), ranked.end(),
                   [](const auto& a, const auto& c) { return a.second > c.second; });
  for (size_t i = 0; i < ranked.size(); ++i) {
    s.class_order[ranked[i].first] = static_cast<int>(i);
    s.class_frequencies[ranked[i].first] =
        static_cast<double>(ranked[i].second) / static_cast<double>(total);
  }
  return s;
}

namespace {

using json = nlohmann::json;
using ojson = nlohmann::ordered_json;

// The shortest decimal that reads back as the same float, as a double: 0.045f is
// written as 0.045, not 0.04500000178813934.
double float_for_json(float v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  *r.ptr = '\0';
  return std::strtod(buf, nullptr);
}

class Reader {
 public:
  Reader(const json& j, const std::string& where) : j_(j), where_(where) {}

  const json& need(const char* key) const {
    const auto it = j_.find(key);
    if (it == j_.end()) throw_input_error(where_, std::string("missing key '") + key + "'");
    return *it;
  }

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw_input_error(where_, key + ": " + what);
  }

  float number(const json& v, const std::string& key) const {
    if (!v.is_number()) fail(key, std::string("expected a number, got ") + v.type_name());
    const double d = v.get<double>();
    // Values up to FLT_MAX + half an ulp round to FLT_MAX (e.g. "3.4028235e+38").
    constexpr double kRoundsToMax = 3.4028235677973366e38;
    if (!(std::abs(d) < kRoundsToMax)) fail(key, "value " + v.dump() + " is not a finite float");
    constexpr float kMax = std::numeric_limits<float>::max();
    return std::abs(d) > kMax ? std::copysign(kMax, static_cast<float>(d > 0 ? 1 : -1))
                              : static_cast<float>(d);
  }

  int integer(const json& v, const std::string& key) const {
    if (!v.is_number()) fail(key, std::string("expected an integer, got ") + v.type_name());
    const double d = v.get<double>();
    if (!std::isfinite(d) || d != std::floor(d) || d < 0 || d > std::numeric_limits<int>::max()) {
      fail(key, "value " + v.dump() + " is not a non-negative integer");
    }
    return v.is_number_integer() ? static_cast<int>(v.get<int64_t>()) : static_cast<int>(d);
  }

  template <size_t N>
  std::array<float, N> floats(const char* key) const {
    const json& v = need(key);
    if (!v.is_array() || v.size() != N) {
      fail(key,
           "expected a list of " + std::to_string(N) + " numbers, got " +
               (v.is_array() ? std::to_string(v.size()) + " items" : std::string(v.type_name())));
    }
    std::array<float, N> out{};
    for (size_t i = 0; i < N; ++i)
      out[i] = number(v[i], std::string(key) + "[" + std::to_string(i) + "]");
    for (size_t i = 0; i < N / 2; ++i) {
      if (out[i] > out[i + N / 2]) {
        fail(key, "min " + std::to_string(out[i]) + " > max " + std::to_string(out[i + N / 2]) +
                      " at index " + std::to_string(i));
      }
    }
    return out;
  }

  std::vector<std::string> strings(const char* key) const {
    const json& v = need(key);
    if (!v.is_array()) fail(key, std::string("expected a list of strings, got ") + v.type_name());
    std::vector<std::string> out;
    std::set<std::string> seen;
    for (size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string() || v[i].get_ref<const std::string&>().empty()) {
        fail(key, "item " + std::to_string(i) + " is not a non-empty string");
      }
      out.push_back(v[i].get<std::string>());
      if (!seen.insert(out.back()).second) fail(key, "repeats the label '" + out.back() + "'");
    }
    return out;
  }

  // A {label: value} object whose labels are all in `known`.
  template <typename F>
  void label_map(const char* key, const std::vector<std::string>& known, F&& each) const {
    const json& v = need(key);
    if (!v.is_object()) fail(key, std::string("expected an object, got ") + v.type_name());
    for (auto it = v.begin(); it != v.end(); ++it) {
      if (std::find(known.begin(), known.end(), it.key()) == known.end()) {
        fail(key, "unknown class '" + it.key() + "' (not in object_types)");
      }
      each(it.key(), it.value(), std::string(key) + "." + it.key());
    }
  }

 private:
  const json& j_;
  const std::string& where_;
};

}  // namespace

DatasetStats DatasetStats::parse(std::string_view json_text, const std::string& where) {
  json j;
  try {
    j = json::parse(json_text.begin(), json_text.end());
  } catch (const json::exception& e) {
    throw_input_error(where, std::string("invalid JSON: ") + e.what());
  }
  if (!j.is_object())
    throw_input_error(where, std::string("expected a JSON object, got ") + j.type_name());
  const Reader r(j, where);
  DatasetStats s;
  s.bounds_translations = r.floats<6>("bounds_translations");
  s.bounds_sizes = r.floats<6>("bounds_sizes");
  s.bounds_angles = r.floats<2>("bounds_angles");
  s.class_labels = r.strings("class_labels");
  if (s.class_labels.size() < 3 || s.class_labels[s.class_labels.size() - 2] != "start" ||
      s.class_labels.back() != "end") {
    r.fail("class_labels", "must be the object types followed by \"start\", \"end\"");
  }
  const std::vector<std::string> types(s.class_labels.begin(), s.class_labels.end() - 2);
  s.object_types = r.strings("object_types");
  if (s.object_types != types) {
    r.fail("object_types", "differs from class_labels without \"start\", \"end\"");
  }
  r.label_map("class_frequencies", types,
              [&](const std::string& k, const json& v, const std::string& key) {
                const float f = r.number(v, key);
                if (f < 0 || f > 1) r.fail(key, "frequency " + v.dump() + " is outside [0, 1]");
                s.class_frequencies[k] = v.get<double>();
              });
  r.label_map("class_order", types,
              [&](const std::string& k, const json& v, const std::string& key) {
                s.class_order[k] = r.integer(v, key);
              });
  r.label_map("count_furniture", types,
              [&](const std::string& k, const json& v, const std::string& key) {
                s.count_furniture[k] = r.integer(v, key);
              });
  if (const auto it = j.find("room_type"); it != j.end() && !it->is_null()) {
    if (!it->is_string())
      r.fail("room_type", std::string("expected a string, got ") + it->type_name());
    s.room_type = it->get<std::string>();
  }
  if (const auto it = j.find("object_counts"); it != j.end() && !it->is_null()) {
    if (!it->is_array())
      r.fail("object_counts", std::string("expected a list, got ") + it->type_name());
    for (size_t i = 0; i < it->size(); ++i) {
      s.object_counts.push_back(r.integer((*it)[i], "object_counts[" + std::to_string(i) + "]"));
    }
  }
  return s;
}

DatasetStats DatasetStats::read(const std::filesystem::path& path) {
  return parse(read_file(path), path.string());
}

std::string DatasetStats::to_json() const {
  auto floats = [](const auto& arr) {
    ojson a = ojson::array();
    for (float v : arr) a.push_back(float_for_json(v));
    return a;
  };
  // ATISS orders the per-class objects by descending count (class_order's ranks).
  std::set<std::string> keys;
  for (const auto& kv : count_furniture) keys.insert(kv.first);
  for (const auto& kv : class_order) keys.insert(kv.first);
  for (const auto& kv : class_frequencies) keys.insert(kv.first);
  std::vector<std::string> ranked(keys.begin(), keys.end());
  std::stable_sort(ranked.begin(), ranked.end(), [&](const std::string& a, const std::string& b) {
    const auto ia = class_order.find(a), ib = class_order.find(b);
    const int ra = ia == class_order.end() ? std::numeric_limits<int>::max() : ia->second;
    const int rb = ib == class_order.end() ? std::numeric_limits<int>::max() : ib->second;
    return ra < rb;
  });
  ojson freq = ojson::object(), order = ojson::object(), count = ojson::object();
  for (const auto& k : ranked) {
    if (const auto it = class_frequencies.find(k); it != class_frequencies.end())
      freq[k] = it->second;
    if (const auto it = class_order.find(k); it != class_order.end()) order[k] = it->second;
    if (const auto it = count_furniture.find(k); it != count_furniture.end()) count[k] = it->second;
  }
  ojson j;
  j["bounds_translations"] = floats(bounds_translations);
  j["bounds_sizes"] = floats(bounds_sizes);
  j["bounds_angles"] = floats(bounds_angles);
  j["class_labels"] = class_labels;
  j["object_types"] = object_types;
  j["class_frequencies"] = freq;
  j["class_order"] = order;
  j["count_furniture"] = count;
  if (!room_type.empty()) j["room_type"] = room_type;
  if (!object_counts.empty()) j["object_counts"] = object_counts;
  return j.dump() + "\n";
}

void DatasetStats::write(const std::filesystem::path& path) const {
  write_file_atomic(path, to_json());
}

namespace {

// f(object) of every object in `rooms`, grouped by its index in object_types (other labels
// left out).
template <typename F>
std::vector<std::vector<float>> values_by_type(const std::vector<Layout>& rooms,
                                               const std::vector<std::string>& object_types, F f) {
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < object_types.size(); ++i) index.emplace(object_types[i], i);
  std::vector<std::vector<float>> out(object_types.size());
  for (const auto& room : rooms) {
    for (const auto& o : room.objects) {
      auto it = index.find(o.label);
      if (it != index.end()) out[it->second].push_back(f(o));
    }
  }
  return out;
}

// The q-quantile of v (the lower of the two at a tie), 0 for none; reorders v.
double quantile_of(std::vector<float>& v, double q) {
  if (v.empty()) return 0.0;
  const auto at =
      v.begin() + static_cast<std::ptrdiff_t>(std::floor(q * static_cast<double>(v.size() - 1)));
  std::nth_element(v.begin(), at, v.end());
  return *at;
}

}  // namespace

std::vector<double> class_footprint_quantiles(
    const std::vector<Layout>& rooms, const std::vector<std::string>& object_types, double q,
    double qz, const std::map<std::string, std::vector<double>>& by_class) {
  if (!(q >= 0.0 && q <= 1.0))
    throw InputError("class footprint quantile must be in [0, 1], got " + std::to_string(q));
  if (qz < 0.0) qz = q;
  if (!(qz <= 1.0))
    throw InputError("class footprint quantile z must be in [0, 1], got " + std::to_string(qz));
  std::vector<std::pair<double, double>> at(object_types.size(), {q, qz});
  for (const auto& [name, qs] : by_class) {
    const auto it = std::find(object_types.begin(), object_types.end(), name);
    if (it == object_types.end())
      throw InputError("class footprint quantile for '" + name + "': no such class");
    if (qs.empty() || qs.size() > 2)
      throw InputError("class footprint quantile for '" + name +
                       "': one quantile or two (widths, depths), got " + std::to_string(qs.size()));
    for (double v : qs) {
      if (!(v >= 0.0 && v <= 1.0))
        throw InputError("class footprint quantile for '" + name + "' must be in [0, 1], got " +
                         std::to_string(v));
    }
    at[static_cast<size_t>(it - object_types.begin())] = {qs[0], qs.back()};
  }
  auto hx = values_by_type(rooms, object_types, [](const Object& o) { return o.half_size.x; });
  auto hz = values_by_type(rooms, object_types, [](const Object& o) { return o.half_size.z; });
  std::vector<double> out;
  out.reserve(2 * object_types.size());
  for (size_t i = 0; i < object_types.size(); ++i) {
    out.push_back(quantile_of(hx[i], at[i].first));
    out.push_back(quantile_of(hz[i], at[i].second));
  }
  return out;
}

std::vector<int> overhead_classes(const std::vector<Layout>& rooms,
                                  const std::vector<std::string>& object_types, double height) {
  auto bottoms = values_by_type(rooms, object_types,
                                [](const Object& o) { return o.position.y - o.half_size.y; });
  std::vector<int> out(object_types.size(), 0);
  for (size_t i = 0; i < object_types.size(); ++i) {
    auto& v = bottoms[i];
    if (v.empty()) continue;
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);  // the median
    std::nth_element(v.begin(), mid, v.end());
    out[i] = *mid > height ? 1 : 0;
  }
  return out;
}

}  // namespace cofs
