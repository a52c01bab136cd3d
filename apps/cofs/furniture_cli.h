// The --future options of the commands that write glTF (export, generate, complete):
// replace each box with the closest 3D-FUTURE model of its class (export/furniture.h),
// and the one log line that says how many objects got a model.
#pragma once

#include <CLI/CLI.hpp>

#include <memory>
#include <string>

#include "export/furniture.h"
#include "export/gltf.h"

namespace cofs::cli {

struct FurnitureArgs {
  std::string future;       // 3D-FUTURE-model folder; empty: boxes only
  std::string model_info;   // empty: <future>/model_info.json
  std::string cache;        // bounds cache file; empty: default_furniture_cache()
  std::string fit = "box";  // box | model (FurnitureFit)
};

void add_furniture_options(CLI::App& app, FurnitureArgs& a);

// The catalogue the options name, nullptr without --future. Checks the paths and the fit
// (InputError naming the path or option) and reads model_info.json; measures no model.
std::unique_ptr<FurnitureCatalog> open_furniture(const FurnitureArgs& a);

GlbOptions glb_options(const FurnitureArgs& a, FurnitureCatalog* catalog);

// "furniture: N of M objects as 3D-FUTURE models (K models, T textured); B boxes (...)".
void log_furniture_summary(const GlbSummary& s);

}  // namespace cofs::cli
