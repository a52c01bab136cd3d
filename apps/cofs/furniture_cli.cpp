// --future options (see furniture_cli.h).
#include "furniture_cli.h"

#include <spdlog/spdlog.h>

#include "core/error.h"

namespace cofs::cli {

void add_furniture_options(CLI::App& app, FurnitureArgs& a) {
  app.add_option(
      "--future", a.future,
      "3D-FUTURE-model folder: draw each object as the model of its class closest in size "
      "(boxes remain where a class has none); implies --glb");
  app.add_option("--model-info", a.model_info,
                 "3D-FUTURE model_info.json (default: <--future>/model_info.json)");
  app.add_option(
      "--future-cache", a.cache,
      "file caching the models' bounds (default: $XDG_CACHE_HOME/cofs/future_bounds.tsv)");
  app.add_option("--future-fit", a.fit,
                 "box: scale each model to its box per axis; model: keep its size (ATISS)")
      ->capture_default_str();
}

std::unique_ptr<FurnitureCatalog> open_furniture(const FurnitureArgs& a) {
  if (a.future.empty()) {
    if (!a.model_info.empty()) throw InputError("--model-info needs --future");
    return nullptr;
  }
  try {
    furniture_fit(a.fit);
  } catch (const InputError& e) {
    rethrow_with_context("--future-fit", e);
  }
  FurnitureCatalogOptions o;
  o.future_dir = a.future;
  o.model_info = a.model_info;
  o.cache = a.cache.empty() ? default_furniture_cache() : std::filesystem::path(a.cache);
  return std::make_unique<FurnitureCatalog>(o);
}

GlbOptions glb_options(const FurnitureArgs& a, FurnitureCatalog* catalog) {
  GlbOptions o;
  o.furniture = catalog;
  if (catalog != nullptr) o.fit = furniture_fit(a.fit);
  return o;
}

void log_furniture_summary(const GlbSummary& s) {
  std::string boxes;
  for (const auto& [label, n] : s.boxes_by_class) {
    boxes += (boxes.empty() ? "" : ", ") + label + " x" + std::to_string(n);
  }
  spdlog::info(
      "furniture: {} of {} objects as 3D-FUTURE models ({} models, {} textured); {} boxes{}",
      s.furnished, s.furnished + s.boxes, s.models, s.textured, s.boxes,
      boxes.empty() ? "" : " (" + boxes + ")");
}

}  // namespace cofs::cli
