// libFuzzer target: the raw 3D-FRONT inputs of `cofs import-3dfront` on arbitrary text.
// The first byte picks the parser: house JSON (parse_front_house, then every piece's box
// and every room's floor union, as the importer does), 3D-FUTURE model_info.json, or a
// raw_model.obj (parse_obj_bounds). InputError is fine; anything else is a bug. What a
// house yields must hold together: face indices within the room's floor vertices.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.h"
#include "data/front_house.h"
#include "data/obj_bounds.h"
#include "layout/layout.h"

namespace {

void fuzz_house(std::string_view text) {
  const cofs::FrontHouse h = cofs::parse_front_house(text, "fuzz", "fuzz.json");
  cofs::ObjBounds unit;
  unit.min = {-0.5, 0.0, -0.5};
  unit.max = {0.5, 1.0, 0.5};
  for (const auto& r : h.rooms) {
    for (const auto& f : r.floor_faces) {
      for (int64_t k : f) {
        if (k < 0 || k >= static_cast<int64_t>(r.floor_vertices.size())) __builtin_trap();
      }
    }
    for (const auto& p : r.pieces) {
      try {
        const cofs::FrontBox b = cofs::front_piece_box(p, unit);
        if (!(std::abs(b.yaw) <= 3.1415927)) __builtin_trap();
      } catch (const cofs::InputError&) {
      }
    }
    if (!r.invalid.empty() || r.floor_faces.empty()) continue;
    try {
      const auto c = cofs::front_floor_centroid(r.floor_vertices);
      (void)cofs::FloorPlan::from_triangles(
          r.floor_vertices, r.floor_faces,
          cofs::Vec3{static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2])});
    } catch (const cofs::InputError&) {
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    switch (data[0] % 3) {
      case 0:
        fuzz_house(text);
        break;
      case 1:
        (void)cofs::parse_front_model_info(text, "model_info.json");
        break;
      default: {
        const cofs::ObjBounds b = cofs::parse_obj_bounds(text, "raw_model.obj");
        for (int k = 0; k < 3; ++k) {
          if (!(b.min[k] <= b.max[k])) __builtin_trap();
        }
      }
    }
  } catch (const cofs::InputError&) {
  }
  return 0;
}
