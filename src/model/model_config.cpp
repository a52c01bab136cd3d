#include "model/model_config.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <functional>
#include <map>

#include "core/error.h"
#include "layout/layout.h"

namespace cofs {

namespace {

using Json = nlohmann::json;

struct Field {
  std::function<Json(const ModelConfig&)> get;
  std::function<void(ModelConfig&, const Json&)> put;
};

template <typename T>
Field field(T ModelConfig::*m) {
  return {[m](const ModelConfig& c) { return Json(c.*m); },
          [m](ModelConfig& c, const Json& j) { c.*m = j.get<T>(); }};
}

const std::map<std::string, Field>& fields() {
  static const std::map<std::string, Field> f = {
      {"n_classes", field(&ModelConfig::n_classes)},
      {"max_objects", field(&ModelConfig::max_objects)},
      {"d_model", field(&ModelConfig::d_model)},
      {"n_heads", field(&ModelConfig::n_heads)},
      {"d_ff", field(&ModelConfig::d_ff)},
      {"n_encoder_layers", field(&ModelConfig::n_encoder_layers)},
      {"n_decoder_layers", field(&ModelConfig::n_decoder_layers)},
      {"dropout", field(&ModelConfig::dropout)},
      {"norm_first", field(&ModelConfig::norm_first)},
      {"n_mixtures", field(&ModelConfig::n_mixtures)},
      {"head_hidden", field(&ModelConfig::head_hidden)},
      {"head_hidden2", field(&ModelConfig::head_hidden2)},
      {"resnet_width", field(&ModelConfig::resnet_width)},
      {"mask_size", field(&ModelConfig::mask_size)},
      {"value_encoding_dims", field(&ModelConfig::value_encoding_dims)},
      {"value_encoding_min_freq", field(&ModelConfig::value_encoding_min_freq)},
      {"object_summary", field(&ModelConfig::object_summary)},
      {"attribute_order", field(&ModelConfig::attribute_order)},
      {"occupancy", field(&ModelConfig::occupancy)},
      {"occupancy_frame", field(&ModelConfig::occupancy_frame)},
      {"translation_grid", field(&ModelConfig::translation_grid)},
      {"translation_fit", field(&ModelConfig::translation_fit)},
      {"translation_fit_footprint", field(&ModelConfig::translation_fit_footprint)},
      {"class_footprints", field(&ModelConfig::class_footprints)},
      {"class_footprint_quantile", field(&ModelConfig::class_footprint_quantile)},
      {"class_footprint_quantile_z", field(&ModelConfig::class_footprint_quantile_z)},
      {"class_footprint_quantile_by_class", field(&ModelConfig::class_footprint_quantile_by_class)},
      {"class_overhead", field(&ModelConfig::class_overhead)},
      {"angle_fit", field(&ModelConfig::angle_fit)},
      {"angle_fit_overlap", field(&ModelConfig::angle_fit_overlap)},
      {"angle_fit_walls", field(&ModelConfig::angle_fit_walls)},
      {"angle_fit_wall_classes", field(&ModelConfig::angle_fit_wall_classes)},
  };
  return f;
}

void require(bool ok, const std::string& what) {
  if (!ok) throw InputError("model config: " + what);
}

// Each of a per-class table's entries is 0 or 1.
void require_flags(const std::vector<int>& flags, const std::string& name) {
  for (size_t i = 0; i < flags.size(); ++i) {
    require(flags[i] == 0 || flags[i] == 1,
            name + "[" + std::to_string(i) + "] must be 0 or 1, got " + std::to_string(flags[i]));
  }
}

// The attribute groups of attribute_order: name, first attribute, attributes.
struct Group {
  const char* name;
  int first, count;
};
constexpr std::array<Group, 3> kGroups = {{{"translation", 0, 3}, {"size", 3, 3}, {"angle", 6, 1}}};

// attribute_order as group indices into kGroups; throws InputError unless it names each
// group exactly once.
std::array<int, 3> parse_attribute_order(const std::string& text) {
  const std::string what =
      "attribute_order must be a comma-separated permutation of "
      "translation, size and angle, got '" +
      text + "'";
  std::array<int, 3> order{};
  std::array<bool, 3> seen{};
  size_t start = 0;
  for (size_t n = 0;; ++n) {
    const size_t comma = text.find(',', start);
    const std::string name =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    int g = -1;
    for (int i = 0; i < 3; ++i) {
      if (name == kGroups[static_cast<size_t>(i)].name) g = i;
    }
    require(g >= 0 && n < 3 && !seen[static_cast<size_t>(g)], what);
    seen[static_cast<size_t>(g)] = true;
    order[n] = g;
    if (comma == std::string::npos) {
      require(n == 2, what);
      return order;
    }
    start = comma + 1;
  }
}

}  // namespace

void ModelConfig::validate() const {
  require(n_classes >= 1 && n_classes <= 1000,
          "n_classes must be in [1, 1000], got " + std::to_string(n_classes));
  require(max_objects >= 1 && max_objects <= 256,
          "max_objects must be in [1, 256], got " + std::to_string(max_objects));
  require(d_model >= 8 && d_model % 2 == 0,
          "d_model must be even and >= 8, got " + std::to_string(d_model));
  require(n_heads >= 1 && d_model % n_heads == 0, "n_heads must divide d_model (" +
                                                      std::to_string(d_model) + "), got " +
                                                      std::to_string(n_heads));
  require(d_ff >= 1, "d_ff must be >= 1, got " + std::to_string(d_ff));
  require(n_encoder_layers >= 0 && n_encoder_layers <= 64, "n_encoder_layers out of range");
  require(n_decoder_layers >= 1 && n_decoder_layers <= 64, "n_decoder_layers out of range");
  require(dropout >= 0.0 && dropout < 1.0,
          "dropout must be in [0, 1), got " + std::to_string(dropout));
  require(n_mixtures >= 1 && n_mixtures <= 64, "n_mixtures must be in [1, 64]");
  require(head_hidden >= 1 && head_hidden2 >= 1, "head sizes must be >= 1");
  require(resnet_width >= 4 && resnet_width % 4 == 0, "resnet_width must be a multiple of 4, >= 4");
  require(mask_size >= 16 && mask_size % 16 == 0, "mask_size must be a multiple of 16, >= 16");
  require(std::isfinite(value_encoding_min_freq) && value_encoding_min_freq > 0 &&
              value_encoding_min_freq <= kAtissMinFrequency,
          "value_encoding_min_freq must be in (0, 2 pi], got " +
              std::to_string(value_encoding_min_freq));
  require(value_encoding_dims == d_model,
          "value_encoding_dims must equal d_model (" + std::to_string(d_model) + ")");
  parse_attribute_order(attribute_order);
  if (occupancy) {
    require(occupancy_frame.size() == 11,
            "occupancy needs occupancy_frame: 11 numbers (lo, hi of tx, tz, sx, sz, yaw, then "
            "the floor-mask half-side), got " +
                std::to_string(occupancy_frame.size()));
    for (size_t i = 0; i < 11; ++i) {
      require(std::isfinite(occupancy_frame[i]),
              "occupancy_frame[" + std::to_string(i) + "] is not finite");
    }
    for (size_t i = 0; i < 10; i += 2) {
      require(occupancy_frame[i + 1] > occupancy_frame[i],
              "occupancy_frame: bound " + std::to_string(i / 2) + " has hi " +
                  std::to_string(occupancy_frame[i + 1]) + " <= lo " +
                  std::to_string(occupancy_frame[i]));
    }
    require(occupancy_frame[10] > 0, "occupancy_frame: floor-mask half-side must be > 0, got " +
                                         std::to_string(occupancy_frame[10]));
  }
  require(
      translation_grid == 0 || (translation_grid >= 2 && translation_grid <= 128),
      "translation_grid must be 0 (off) or in [2, 128], got " + std::to_string(translation_grid));
  require(translation_grid == 0 || occupancy,
          "translation_grid reads the occupancy raster: it needs occupancy: true");
  if (angle_fit) {
    require(occupancy,
            "angle_fit reads the floor mask in the occupancy frame: it needs "
            "occupancy: true");
    const auto slots = decoder_slots();
    const int yaw = slots[1 + kYaw];
    require(slots[1 + kTx] < yaw && slots[1 + kTz] < yaw && slots[1 + kSx] < yaw &&
                slots[1 + kSz] < yaw,
            "angle_fit reads the object's position and sizes when it draws the yaw: "
            "attribute_order must put angle after translation and size, got '" +
                attribute_order + "'");
  }
  require(!angle_fit_overlap || angle_fit,
          "angle_fit_overlap adds to the yaw fit's penalty: it needs angle_fit: true");
  require(angle_fit_walls == "all" || angle_fit_walls == "wall_standing",
          "angle_fit_walls must be 'all' or 'wall_standing', got '" + angle_fit_walls + "'");
  if (angle_fit && angle_fit_walls == "wall_standing") {
    require(angle_fit_wall_classes.size() == static_cast<size_t>(n_classes),
            "angle_fit_walls 'wall_standing' needs angle_fit_wall_classes: one 0 / 1 per class (" +
                std::to_string(n_classes) + "), got " +
                std::to_string(angle_fit_wall_classes.size()));
    require_flags(angle_fit_wall_classes, "angle_fit_wall_classes");
  }
  if (translation_fit) {
    require(translation_grid > 0,
            "translation_fit weights the grid's cells: it needs "
            "translation_grid > 0");
    require(translation_fit_footprint == "own" || translation_fit_footprint == "class",
            "translation_fit_footprint must be 'own' or 'class', got '" +
                translation_fit_footprint + "'");
    if (translation_fit_footprint == "own") {
      const auto slots = decoder_slots();
      const int tx = slots[1 + kTx];
      require(slots[1 + kSx] < tx && slots[1 + kSz] < tx && slots[1 + kYaw] < tx,
              "translation_fit reads the object's sizes and yaw when it draws tx: attribute_order "
              "must put size and angle before translation (e.g. size,angle,translation), or "
              "translation_fit_footprint be 'class', got '" +
                  attribute_order + "'");
    } else {
      require(class_footprints.size() == 2 * static_cast<size_t>(n_classes),
              "translation_fit_footprint 'class' needs class_footprints: 2 numbers (half sizes "
              "x, z) per class, " +
                  std::to_string(2 * n_classes) + ", got " +
                  std::to_string(class_footprints.size()));
      require(class_overhead.empty() || class_overhead.size() == static_cast<size_t>(n_classes),
              "class_overhead: one 0 / 1 per class (" + std::to_string(n_classes) +
                  ") or none, got " + std::to_string(class_overhead.size()));
      require_flags(class_overhead, "class_overhead");
      require(class_footprint_quantile >= 0.0 && class_footprint_quantile <= 1.0,
              "class_footprint_quantile must be in [0, 1], got " +
                  std::to_string(class_footprint_quantile));
      require(class_footprint_quantile_z <= 1.0,
              "class_footprint_quantile_z must be in [0, 1] (or negative: as "
              "class_footprint_quantile), got " +
                  std::to_string(class_footprint_quantile_z));
      for (const auto& [name, q] : class_footprint_quantile_by_class) {
        require(!q.empty() && q.size() <= 2,
                "class_footprint_quantile_by_class '" + name +
                    "': one quantile (widths and depths) or two (widths, depths), got " +
                    std::to_string(q.size()));
        for (double v : q) {
          require(v >= 0.0 && v <= 1.0, "class_footprint_quantile_by_class '" + name +
                                            "': quantiles must be in [0, 1], got " +
                                            std::to_string(v));
        }
      }
      for (size_t i = 0; i < class_footprints.size(); ++i) {
        require(std::isfinite(class_footprints[i]) && class_footprints[i] >= 0.0 &&
                    class_footprints[i] < 100.0,
                "class_footprints[" + std::to_string(i) +
                    "] must be a half size in [0, 100) m, got " +
                    std::to_string(class_footprints[i]));
      }
    }
  }
}

std::array<int, kTokensPerObject> ModelConfig::decoder_tokens() const {
  std::array<int, kTokensPerObject> tokens{};
  size_t slot = 1;
  for (int g : parse_attribute_order(attribute_order)) {
    const Group& group = kGroups[static_cast<size_t>(g)];
    for (int i = 0; i < group.count; ++i) tokens[slot++] = 1 + group.first + i;
  }
  return tokens;
}

std::array<int, kTokensPerObject> ModelConfig::decoder_slots() const {
  const auto tokens = decoder_tokens();
  std::array<int, kTokensPerObject> slots{};
  for (int r = 0; r < kTokensPerObject; ++r)
    slots[static_cast<size_t>(tokens[static_cast<size_t>(r)])] = r;
  return slots;
}

std::string ModelConfig::to_json() const {
  Json j;
  for (const auto& [k, f] : fields()) j[k] = f.get(*this);
  return j.dump();
}

ModelConfig ModelConfig::from_json(const std::string& text, const std::string& where) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(where + ": model config is not valid JSON: " + e.what());
  }
  if (!j.is_object()) throw InputError(where + ": model config must be a JSON object");
  ModelConfig c;
  c.value_encoding_min_freq = kAtissMinFrequency;  // checkpoints written before the field existed
  for (const auto& [k, v] : j.items()) {
    const auto it = fields().find(k);
    if (it == fields().end()) throw InputError(where + ": unknown model config field '" + k + "'");
    try {
      it->second.put(c, v);
    } catch (const std::exception& e) {
      throw InputError(where + ": model config field '" + k + "': " + e.what());
    }
  }
  try {
    c.validate();
  } catch (const InputError& e) {
    rethrow_with_context(where, e);
  }
  return c;
}

void ModelConfig::set(const std::string& key, const std::string& value) {
  const auto it = fields().find(key);
  if (it == fields().end()) throw InputError("unknown model setting '" + key + "'");
  Json v;
  try {
    v = Json::parse(value);
  } catch (const std::exception&) {
    v = value;
  }
  // A list field (occupancy_frame) also takes comma-separated items, as a YAML sequence
  // arrives, or nothing.
  if (v.is_string() && it->second.get(*this).is_array()) {
    try {
      v = Json::parse("[" + value + "]");
    } catch (const std::exception&) {
      throw InputError("model setting '" + key + "': cannot use value '" + value +
                       "' (comma-separated numbers)");
    }
  }
  try {
    it->second.put(*this, v);
  } catch (const std::exception& e) {
    throw InputError("model setting '" + key + "': cannot use value '" + value + "'");
  }
}

}  // namespace cofs
