// The shared plausibility tests (see the header).
#include "layout/plausibility.h"

#include <algorithm>

#include "layout/geometry.h"

namespace cofs {

double overlap_limit(const Object& a, const Object& b) {
  return std::max(kOverlapArea, kOverlapShare * std::min(footprint_area(a), footprint_area(b)));
}

bool on_floor(const Object& o, const FloorPlan& floor, double* distance, double* area) {
  const double d = outside_distance(o, floor);
  const double a = outside_area(o, floor);
  if (distance) *distance = d;
  if (area) *area = a;
  return d <= kOutsideDistance && a <= kOutsideShare * footprint_area(o);
}

double bottom_height(const Object& o) {
  return static_cast<double>(o.position.y) - o.half_size.y;
}

}  // namespace cofs
