// dataset_stats.txt (ATISS's JSON of dataset-wide statistics, computed on train+val)
// and the normalisation of the 7 continuous attributes to [-1, 1] by its bounds.
#pragma once

#include <array>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "layout/layout.h"

namespace cofs {

// Per-attribute [lo, hi] bounds; normalisation clips to the bounds and maps to [-1, 1].
struct AttrBounds {
  std::array<float, kNumAttrs> lo{};
  std::array<float, kNumAttrs> hi{};
  float normalize(int attr, float value) const;   // clipped to [-1, 1]
  float denormalize(int attr, float unit) const;  // unit clipped to [-1, 1]
  bool contains(int attr, float value, float tol = 1e-4f) const;
};

struct DatasetStats {
  std::array<float, 6> bounds_translations{};  // min x y z, max x y z
  std::array<float, 6> bounds_sizes{};         // half sizes, min xyz then max xyz
  std::array<float, 2> bounds_angles{};        // min, max (radians)
  std::vector<std::string> class_labels;       // object_types + "start", "end"
  std::vector<std::string> object_types;       // sorted
  std::map<std::string, double> class_frequencies;
  std::map<std::string, int> class_order;      // label -> rank by frequency (0 = most common)
  std::map<std::string, int> count_furniture;  // label -> number of objects
  std::string room_type;                       // cofs extension (absent in ATISS files)
  std::vector<int> object_counts;              // cofs extension: histogram, index = #objects

  AttrBounds bounds() const;
  int n_object_types() const { return static_cast<int>(object_types.size()); }
  int class_index(std::string_view label) const;  // -1 if unknown

  // Computes the statistics of `rooms` (pass train+val only) for the given object types.
  static DatasetStats compute(const std::vector<Layout>& rooms,
                              const std::vector<std::string>& object_types,
                              const std::string& room_type);

  // Parses the JSON text; `where` (a path) prefixes every InputError.
  static DatasetStats parse(std::string_view json_text, const std::string& where);
  static DatasetStats read(const std::filesystem::path& path);
  std::string to_json() const;
  void write(const std::filesystem::path& path) const;  // atomic
};

// The q-quantile (0 <= q <= 1, the lower of the two at a tie) of the half sizes x and z
// (metres, local axes) of each object type's objects in `rooms`, 2 numbers per entry of
// object_types in its order (0, 0 for a type no room has; other labels are ignored).
// ModelConfig::class_footprints (q = 0.05: a small footprint of the class). The z half
// sizes at qz where qz >= 0, else at q. by_class overrides both for the classes it names
// ({q} or {q, qz}, ModelConfig::class_footprint_quantile_by_class); a name not in
// object_types, or a quantile outside [0, 1], is an InputError.
std::vector<double> class_footprint_quantiles(
    const std::vector<Layout>& rooms, const std::vector<std::string>& object_types, double q,
    double qz = -1.0, const std::map<std::string, std::vector<double>>& by_class = {});

// 1 for each object type whose objects stand off the floor in `rooms` (the median of their
// bottoms, position y - half size y, above `height` metres: ceiling and pendant lamps), 0
// else (and for a type no room has). ModelConfig::class_overhead (height 1.0).
std::vector<int> overhead_classes(const std::vector<Layout>& rooms,
                                  const std::vector<std::string>& object_types, double height);

}  // namespace cofs
