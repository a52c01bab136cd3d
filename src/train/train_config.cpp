#include "train/train_config.h"

#include <algorithm>
#include <cmath>

#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include "core/constants.h"
#include "core/error.h"
#include "core/file_io.h"
#include "core/parse.h"

namespace cofs {

namespace {

using Json = nlohmann::json;

std::vector<std::string> parse_list(const std::string& v) {
  std::string s = v;
  if (!s.empty() && s.front() == '[' && s.back() == ']') s = s.substr(1, s.size() - 2);
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto b = item.find_first_not_of(" \t'\"");
    const auto e = item.find_last_not_of(" \t'\"");
    if (b != std::string::npos) out.push_back(item.substr(b, e - b + 1));
  }
  return out;
}

template <typename T>
T parse_number(const std::string& key, const std::string& v) {
  std::optional<T> out;
  if constexpr (std::is_same_v<T, uint64_t>) {
    out = parse_unsigned(v);
  } else if constexpr (std::is_integral_v<T>) {
    const auto n =
        parse_integer_in(v, std::numeric_limits<T>::min(), std::numeric_limits<T>::max());
    if (n) out = static_cast<T>(*n);
  } else {
    out = parse_finite(v);
  }
  if (!out) throw InputError("config key '" + key + "': '" + v + "' is not a valid number");
  return *out;
}

struct Key {
  std::function<void(TrainConfig&, const std::string&, const std::string&)> set;
  std::function<Json(const TrainConfig&)> get;
};

template <typename T>
Key num(T TrainConfig::*m) {
  return {[m](TrainConfig& c, const std::string& k, const std::string& v) {
            c.*m = parse_number<T>(k, v);
          },
          [m](const TrainConfig& c) { return Json(c.*m); }};
}
Key str(std::string TrainConfig::*m) {
  return {[m](TrainConfig& c, const std::string&, const std::string& v) { c.*m = v; },
          [m](const TrainConfig& c) { return Json(c.*m); }};
}
Key list(std::vector<std::string> TrainConfig::*m) {
  return {[m](TrainConfig& c, const std::string&, const std::string& v) { c.*m = parse_list(v); },
          [m](const TrainConfig& c) { return Json(c.*m); }};
}

const std::map<std::string, Key>& keys() {
  static const std::map<std::string, Key> k = {
      {"data.dataset", str(&TrainConfig::dataset)},
      {"data.train_splits", list(&TrainConfig::train_splits)},
      {"data.val_splits", list(&TrainConfig::val_splits)},
      {"data.augment_rotation", str(&TrainConfig::augment_rotation)},
      {"data.max_objects", num(&TrainConfig::max_objects)},
      {"data.dequantize_bins", num(&TrainConfig::dequantize_bins)},
      {"data.size_order_share", num(&TrainConfig::size_order_share)},
      {"data.dequantize_angle_bins", num(&TrainConfig::dequantize_angle_bins)},
      {"data.dequantize_angle_bins_final", num(&TrainConfig::dequantize_angle_bins_final)},
      {"data.dequantize_anneal_start", num(&TrainConfig::dequantize_anneal_start)},
      {"data.dequantize_anneal_steps", num(&TrainConfig::dequantize_anneal_steps)},
      {"training.batch_size", num(&TrainConfig::batch_size)},
      {"training.lr", num(&TrainConfig::lr)},
      {"training.weight_decay", num(&TrainConfig::weight_decay)},
      {"training.warmup_steps", num(&TrainConfig::warmup_steps)},
      {"training.lr_schedule", str(&TrainConfig::lr_schedule)},
      {"training.lr_final_ratio", num(&TrainConfig::lr_final_ratio)},
      {"training.grad_clip", num(&TrainConfig::grad_clip)},
      {"training.epochs", num(&TrainConfig::epochs)},
      {"training.max_steps", num(&TrainConfig::max_steps)},
      {"training.seed", num(&TrainConfig::seed)},
      {"training.mask_min", num(&TrainConfig::mask_min)},
      {"training.mask_max", num(&TrainConfig::mask_max)},
      {"training.mask_prefix_share", num(&TrainConfig::mask_prefix_share)},
      {"training.workers", num(&TrainConfig::workers)},
      {"training.ema_decay", num(&TrainConfig::ema_decay)},
      {"training.log_every", num(&TrainConfig::log_every)},
      {"training.checkpoint_every", num(&TrainConfig::checkpoint_every)},
      {"training.init_from", str(&TrainConfig::init_from)},
      {"validation.every_epochs", num(&TrainConfig::val_every_epochs)},
      {"validation.every_steps", num(&TrainConfig::val_every_steps)},
      {"validation.batch_size", num(&TrainConfig::val_batch_size)},
      {"validation.max_rooms", num(&TrainConfig::val_max_rooms)},
      {"validation.sample_rooms", num(&TrainConfig::val_sample_rooms)},
      {"validation.sample_every", num(&TrainConfig::val_sample_every)},
      {"validation.sample_refresh", str(&TrainConfig::val_sample_refresh)},
  };
  return k;
}

void require(bool ok, const std::string& msg) {
  if (!ok) throw InputError("config: " + msg);
}

std::string scalar_text(const YAML::Node& n) {
  if (n.IsSequence()) {
    std::string s;
    for (const auto& e : n) s += (s.empty() ? "" : ",") + e.as<std::string>();
    return s;
  }
  return n.as<std::string>();
}

}  // namespace

void TrainConfig::validate() const {
  require(augment_rotation == "any" || augment_rotation == "quarter" || augment_rotation == "none",
          "data.augment_rotation must be any, quarter or none, got '" + augment_rotation + "'");
  require(!train_splits.empty(), "data.train_splits is empty");
  require(max_objects >= 0, "data.max_objects must be >= 0");
  require(std::isfinite(dequantize_bins) && dequantize_bins >= 0 && dequantize_bins <= 16,
          "data.dequantize_bins must be in [0, 16], got " + std::to_string(dequantize_bins));
  require(std::isfinite(dequantize_angle_bins) && dequantize_angle_bins >= 0 &&
              dequantize_angle_bins <= 32,
          "data.dequantize_angle_bins must be in [0, 32], got " +
              std::to_string(dequantize_angle_bins));
  require(std::isfinite(dequantize_angle_bins_final) && dequantize_angle_bins_final >= 0 &&
              dequantize_angle_bins_final <= 32,
          "data.dequantize_angle_bins_final must be in [0, 32], got " +
              std::to_string(dequantize_angle_bins_final));
  require(dequantize_anneal_start >= 0, "data.dequantize_anneal_start must be >= 0, got " +
                                            std::to_string(dequantize_anneal_start));
  require(dequantize_anneal_steps >= 0, "data.dequantize_anneal_steps must be >= 0, got " +
                                            std::to_string(dequantize_anneal_steps));
  require(batch_size >= 1, "training.batch_size must be >= 1, got " + std::to_string(batch_size));
  require(lr > 0 && lr < 1, "training.lr must be in (0, 1)");
  require(weight_decay >= 0, "training.weight_decay must be >= 0");
  require(warmup_steps >= 0, "training.warmup_steps must be >= 0");
  require(lr_schedule == "constant" || lr_schedule == "cosine",
          "training.lr_schedule must be constant or cosine, got '" + lr_schedule + "'");
  require(std::isfinite(lr_final_ratio) && lr_final_ratio >= 0 && lr_final_ratio <= 1,
          "training.lr_final_ratio must be in [0, 1], got " + std::to_string(lr_final_ratio));
  require(grad_clip > 0, "training.grad_clip must be > 0");
  require(epochs >= 1, "training.epochs must be >= 1");
  require(max_steps >= 0, "training.max_steps must be >= 0");
  require(mask_min >= 0 && mask_max <= 1 && mask_min <= mask_max,
          "training.mask_min/mask_max must satisfy 0 <= min <= max <= 1");
  require(std::isfinite(size_order_share) && size_order_share >= 0 && size_order_share <= 1,
          "data.size_order_share must be in [0, 1], got " + std::to_string(size_order_share));
  require(std::isfinite(mask_prefix_share) && mask_prefix_share >= 0 && mask_prefix_share <= 1,
          "training.mask_prefix_share must be in [0, 1], got " + std::to_string(mask_prefix_share));
  require(std::isfinite(ema_decay) && ema_decay >= 0 && ema_decay < 1,
          "training.ema_decay must be in [0, 1), got " + std::to_string(ema_decay));
  require(workers >= 1 && workers <= 64,
          "training.workers must be in [1, 64], got " + std::to_string(workers));
  require(log_every >= 1 && checkpoint_every >= 1,
          "training.log_every/checkpoint_every must be >= 1");
  require(val_every_epochs >= 1 && val_every_steps >= 0, "validation.every_* out of range");
  require(val_batch_size >= 1 && val_max_rooms >= 0,
          "validation.batch_size/max_rooms out of range");
  require(val_sample_rooms >= 0 && val_sample_every >= 1,
          "validation.sample_rooms/sample_every out of range");
  require(
      val_sample_refresh == "token" || val_sample_refresh == "object" ||
          val_sample_refresh == "once",
      "validation.sample_refresh must be token, object or once, got '" + val_sample_refresh + "'");
}

double TrainConfig::lr_at(int64_t step, int64_t total_steps) const {
  // Written as before the schedules existed, so that constant-rate runs are bit-identical.
  if (warmup_steps > 0 && step < warmup_steps)
    return lr * std::min(1.0, (step + 1.0) / warmup_steps);
  if (lr_schedule != "cosine" || total_steps <= warmup_steps) return lr;
  const double t = std::clamp(
      static_cast<double>(step - warmup_steps) / static_cast<double>(total_steps - warmup_steps),
      0.0, 1.0);
  return lr * (lr_final_ratio + (1.0 - lr_final_ratio) * 0.5 * (1.0 + std::cos(kPi * t)));
}

double TrainConfig::dequantize_angle_bins_at(int64_t step) const {
  if (dequantize_anneal_steps <= 0) return dequantize_angle_bins;
  const double t = std::clamp(static_cast<double>(step - dequantize_anneal_start) /
                                  static_cast<double>(dequantize_anneal_steps),
                              0.0, 1.0);
  return dequantize_angle_bins + t * (dequantize_angle_bins_final - dequantize_angle_bins);
}

void TrainConfig::set(const std::string& key, const std::string& value) {
  if (key.rfind("network.", 0) == 0) {
    network.set(key.substr(8), value);
    return;
  }
  const auto it = keys().find(key);
  if (it == keys().end()) throw InputError("unknown config key '" + key + "'");
  it->second.set(*this, key, value);
}

void TrainConfig::apply_override(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw InputError("--set expects section.key=value, got '" + assignment + "'");
  }
  set(assignment.substr(0, eq), assignment.substr(eq + 1));
}

std::string TrainConfig::to_json() const {
  Json j;
  for (const auto& [k, f] : keys()) {
    const auto dot = k.find('.');
    j[k.substr(0, dot)][k.substr(dot + 1)] = f.get(*this);
  }
  j["network"] = Json::parse(network.to_json());
  return j.dump();
}

std::string TrainConfig::to_yaml() const {
  const Json j = Json::parse(to_json());
  YAML::Emitter out;
  out << YAML::BeginMap;
  for (const char* section : {"data", "network", "training", "validation"}) {
    out << YAML::Key << section << YAML::Value << YAML::BeginMap;
    for (const auto& [k, v] : j.at(section).items()) {
      out << YAML::Key << k << YAML::Value;
      if (v.is_array()) {  // strings as they are, numbers as JSON writes them
        std::vector<std::string> items;
        for (const auto& e : v) items.push_back(e.is_string() ? e.get<std::string>() : e.dump());
        out << YAML::Flow << items;
      } else if (v.is_string()) {
        out << v.get<std::string>();
      } else {
        out << v.dump();
      }
    }
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

TrainConfig TrainConfig::from_yaml_text(const std::string& text, const std::string& where) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const std::exception& e) {
    throw InputError(where + ": not valid YAML: " + e.what());
  }
  TrainConfig c;
  if (root.IsNull()) return c;
  if (!root.IsMap()) throw InputError(where + ": expected a map of sections");
  for (const auto& section : root) {
    const std::string name = section.first.as<std::string>();
    if (!section.second.IsMap()) throw InputError(where + ": section '" + name + "' must be a map");
    for (const auto& kv : section.second) {
      const std::string key = name + "." + kv.first.as<std::string>();
      try {
        c.set(key, scalar_text(kv.second));
      } catch (const InputError& e) {
        rethrow_with_context(where, e);
      } catch (const std::exception& e) {
        throw InputError(where + ": " + key + ": " + e.what());
      }
    }
  }
  return c;
}

TrainConfig TrainConfig::from_yaml_file(const std::filesystem::path& path) {
  return from_yaml_text(read_file(path), path.string());
}

}  // namespace cofs
