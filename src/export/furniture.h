// A catalogue of 3D-FUTURE furniture models per room type, and the retrieval that swaps a
// layout's box for a real model (the COFS / ATISS "closest furniture" step).
//
// Index: 3D-FUTURE's model_info.json (model id -> category, front_house.h) mapped to the
// room type's classes with ATISS's tables (front_categories.h); a model of a mapped
// category counts when <future>/<model id>/raw_model.obj exists and parses. Its size is
// the half extent of the OBJ's vertex bounds (obj_bounds.h, the same box the importer
// gives a piece at scale 1). Models are kept in model id order.
//
// Retrieval (ATISS scene_synthesis/datasets/threed_future_dataset.py,
// get_closest_furniture_to_box, used by utils.get_textured_objects to render generated
// scenes): among the models of the query's class, the one minimising the sum of squared
// differences of the three half extents, sum_k (size_k - query_k)^2; on ties the first in
// model id order (ATISS: the first in its list, Python's sort being stable). One difference: ATISS
// searches the furniture instances of the training scenes (each with its 3D-FRONT scale), this
// catalogue the raw models of the 3D-FUTURE folder (scale 1), so any model can be retrieved.
//
// Bounds cache: measuring every model of a room type reads thousands of OBJ files, so
// the bounds are kept in a TSV file the caller names (default_furniture_cache: under
// $XDG_CACHE_HOME/cofs), keyed by the OBJ's absolute path, size and mtime; it is never
// written inside the 3D-FUTURE folder (refused with an InputError).
#pragma once

#include <array>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "layout/layout.h"

namespace cofs {

// How a retrieved mesh is fitted to its box. box (default): centred on the box and scaled
// per axis to its extents, so that the mesh fills exactly the box the model generated
// (what the layout's collision and floor checks saw). model: centred and rotated only,
// at the model's own size, as ATISS's get_textured_objects does (it scales by the
// dataset instance's scale, which is 1 for a raw 3D-FUTURE model).
enum class FurnitureFit { box, model };
// "box" or "model"; InputError otherwise.
FurnitureFit furniture_fit(std::string_view name);

struct FurnitureModel {
  std::string model_id;          // 3D-FUTURE model id (its folder name)
  std::string label;             // our class, e.g. "double_bed"
  std::filesystem::path obj;     // <future>/<model_id>/raw_model.obj
  std::array<double, 3> half{};  // half extents of the OBJ's vertex bounds, metres
};

struct FurnitureCatalogOptions {
  std::filesystem::path future_dir;  // 3D-FUTURE-model folder: <model id>/raw_model.obj
  std::filesystem::path model_info;  // empty: <future_dir>/model_info.json
  std::filesystem::path cache;       // bounds cache file; empty: no cache
};

// What indexing one room type found (models of its mapped categories).
struct FurnitureIndexSummary {
  size_t models = 0;      // usable models
  size_t read = 0;        // OBJ files parsed
  size_t cached = 0;      // bounds taken from the cache
  size_t missing = 0;     // listed in model_info.json, no raw_model.obj
  size_t unreadable = 0;  // raw_model.obj malformed (skipped)
};

// $XDG_CACHE_HOME/cofs/future_bounds.tsv, else $HOME/.cache/cofs/future_bounds.tsv; empty
// when neither variable is set.
std::filesystem::path default_furniture_cache();

class FurnitureCatalog {
 public:
  // Checks the folder and reads model_info.json: InputError naming the path when the
  // folder is missing, model_info.json unreadable or malformed, or the cache file lies
  // inside the 3D-FUTURE folder. Reads no OBJ.
  explicit FurnitureCatalog(FurnitureCatalogOptions opts);
  ~FurnitureCatalog();
  FurnitureCatalog(const FurnitureCatalog&) = delete;
  FurnitureCatalog& operator=(const FurnitureCatalog&) = delete;

  // Measures (or takes from the cache) the models of the room type's categories, once per
  // room type, and saves the cache. InputError for an unknown room type.
  const FurnitureIndexSummary& index(std::string_view room_type);

  // The model of class `label` closest to `half_size` (the retrieval above); nullptr when
  // the room type has no model of that class. Indexes the room type first if needed.
  const FurnitureModel* closest(std::string_view room_type, std::string_view label,
                                const Vec3& half_size);

  // The models of a class, in model id order (indexes first if needed).
  const std::vector<FurnitureModel>& models(std::string_view room_type, std::string_view label);

  const FurnitureCatalogOptions& options() const { return opts_; }

 private:
  struct Index {
    FurnitureIndexSummary summary;
    std::map<std::string, std::vector<FurnitureModel>, std::less<>> by_label;
  };
  class BoundsCache;

  FurnitureCatalogOptions opts_;
  std::map<std::string, std::string> info_;            // model id -> normalised category
  std::map<std::string, Index, std::less<>> indexes_;  // by canonical room type name
  std::unique_ptr<BoundsCache> cache_;
};

}  // namespace cofs
