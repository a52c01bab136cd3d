// The size table of the synthetic furniture: half extents (metres) per class, chosen to
// match typical 3D-FUTURE models (a 1.6-2.0 m wide double bed, 2.0-2.25 m long; 0.56-0.66
// m deep wardrobes 2.0-2.4 m tall; 0.4-0.6 m nightstands, ...).
#include "synth/catalog.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "synth/room_shape.h"

namespace cofs::synth {

namespace {

struct Range {
  double x_lo, x_hi, y_lo, y_hi, z_lo, z_hi;
  bool round = false;  // half z = half x
};

struct Row {
  const char* label;
  Range r;
};

// One row per class (all room types share them); variants are listed separately.
constexpr Row kSizes[] = {
    {"armchair", {0.35, 0.45, 0.38, 0.45, 0.35, 0.45}},
    {"bookshelf", {0.3, 0.6, 0.8, 1.05, 0.14, 0.2}},
    {"cabinet", {0.3, 0.7, 0.3, 0.5, 0.18, 0.25}},
    {"ceiling_lamp", {0.2, 0.45, 0.05, 0.18, 0.2, 0.45, true}},
    {"chair", {0.22, 0.28, 0.4, 0.48, 0.22, 0.28}},
    {"chaise_longue_sofa", {0.8, 1.1, 0.38, 0.45, 0.45, 0.8}},
    {"children_cabinet", {0.3, 0.6, 0.35, 0.6, 0.18, 0.25}},
    {"chinese_chair", {0.25, 0.3, 0.45, 0.55, 0.25, 0.3}},
    {"coffee_table", {0.4, 0.65, 0.2, 0.25, 0.25, 0.4}},
    {"console_table", {0.5, 0.8, 0.38, 0.42, 0.17, 0.22}},
    {"corner_side_table", {0.2, 0.3, 0.25, 0.3, 0.2, 0.3}},
    {"desk", {0.5, 0.8, 0.37, 0.39, 0.25, 0.35}},
    {"dining_chair", {0.2, 0.25, 0.42, 0.5, 0.22, 0.28}},
    {"dining_table", {0.6, 0.8, 0.37, 0.39, 0.4, 0.45}},
    {"double_bed", {0.8, 1.0, 0.45, 0.6, 1.0, 1.12}},
    {"dressing_chair", {0.2, 0.25, 0.2, 0.4, 0.2, 0.25}},
    {"dressing_table", {0.4, 0.6, 0.37, 0.7, 0.2, 0.25}},
    {"kids_bed", {0.45, 0.6, 0.35, 0.85, 0.9, 1.02}},
    {"l_shaped_sofa", {1.2, 1.6, 0.38, 0.45, 0.75, 0.95}},
    {"lazy_sofa", {0.35, 0.5, 0.3, 0.45, 0.35, 0.5}},
    {"loveseat_sofa", {0.65, 0.9, 0.38, 0.45, 0.4, 0.48}},
    {"lounge_chair", {0.35, 0.45, 0.38, 0.5, 0.38, 0.5}},
    {"multi_seat_sofa", {1.0, 1.5, 0.38, 0.45, 0.42, 0.5}},
    {"nightstand", {0.2, 0.3, 0.2, 0.3, 0.18, 0.25}},
    {"pendant_lamp", {0.15, 0.45, 0.2, 0.6, 0.15, 0.45, true}},
    {"round_end_table", {0.2, 0.3, 0.25, 0.3, 0.2, 0.3, true}},
    {"shelf", {0.25, 0.6, 0.3, 1.0, 0.12, 0.2}},
    {"single_bed", {0.45, 0.65, 0.35, 0.5, 0.95, 1.05}},
    {"sofa", {0.7, 1.0, 0.35, 0.42, 0.4, 0.45}},
    {"stool", {0.18, 0.25, 0.2, 0.25, 0.18, 0.25}},
    {"table", {0.35, 0.6, 0.36, 0.38, 0.35, 0.6}},
    {"tv_stand", {0.6, 1.0, 0.2, 0.3, 0.2, 0.25}},
    {"wardrobe", {0.4, 1.2, 1.0, 1.2, 0.28, 0.33}},
    {"wine_cabinet", {0.4, 1.0, 0.9, 1.1, 0.18, 0.25}},
};

Range lookup(std::string_view label, SizeVariant v) {
  if (v == SizeVariant::kLiving) {
    if (label == "tv_stand") return {0.8, 1.3, 0.2, 0.3, 0.2, 0.25};
    if (label == "cabinet") return {0.4, 1.0, 0.3, 0.45, 0.2, 0.25};
    if (label == "coffee_table") return {0.5, 0.7, 0.2, 0.25, 0.3, 0.45};
  }
  if (v == SizeVariant::kBench && label == "stool") return {0.45, 0.7, 0.2, 0.25, 0.2, 0.25};
  if (v == SizeVariant::kRound && label == "coffee_table")
    return {0.35, 0.5, 0.2, 0.25, 0.35, 0.5, true};
  if (v == SizeVariant::kOffice && label == "lounge_chair")
    return {0.28, 0.33, 0.45, 0.55, 0.28, 0.33};
  for (const Row& row : kSizes) {
    if (label == row.label) return row.r;
  }
  return {0.3, 0.3, 0.3, 0.3, 0.3, 0.3};
}

// Rounded to millimetres, as model dimensions are.
float mm(double v) {
  return static_cast<float>(std::round(v * 1000.0) / 1000.0);
}

}  // namespace

Vec3 sample_half_size(std::string_view label, std::mt19937_64& rng, SizeVariant v) {
  const Range r = lookup(label, v);
  Vec3 h;
  h.x = mm(uniform(rng, r.x_lo, r.x_hi));
  h.y = mm(uniform(rng, r.y_lo, r.y_hi));
  h.z = (r.round || v == SizeVariant::kRound) ? h.x : mm(uniform(rng, r.z_lo, r.z_hi));
  return h;
}

}  // namespace cofs::synth
