// The footprint and height tests of a plausible layout, shared by the rules checker
// (synth/rules.h: the synthetic generator's rules, used to score any layout) and the
// sampler's plausibility guard (sample/sampler.h: objects that break them are resampled),
// so that what the guard enforces is what the checker reports.
//   overlap        two floor objects' footprints share more than overlap_limit(): the
//                  larger of 0.01 m^2 and 5% of the smaller footprint
//   outside_floor  a footprint corner more than 0.1 m outside the floor plan, or more
//                  than 10% of the footprint outside it
//   below_floor    a floor object's bottom more than 0.05 m below the floor
//   floating       a floor object's bottom more than 0.1 m above the floor
// Ceiling objects (layout/room_type.h: is_ceiling_object) take part in none of the
// overlap and height tests.
#pragma once

#include "layout/layout.h"

namespace cofs {

inline constexpr double kOverlapArea = 0.01;     // m^2
inline constexpr double kOverlapShare = 0.05;    // of the smaller footprint
inline constexpr double kOutsideDistance = 0.1;  // m a footprint corner may leave the floor
inline constexpr double kOutsideShare = 0.1;     // of the footprint
inline constexpr double kFloating = 0.1;         // m of bottom above the floor
inline constexpr double kBelowFloor = 0.05;      // m of bottom below the floor

// The footprint overlap above which two floor objects overlap: max(kOverlapArea,
// kOverlapShare * the smaller footprint area), m^2.
double overlap_limit(const Object& a, const Object& b);
// The outside_floor test: false when a corner lies more than kOutsideDistance outside the
// floor plan or more than kOutsideShare of the footprint does. `distance` and `area`
// (optional) get the two measures.
bool on_floor(const Object& o, const FloorPlan& floor, double* distance = nullptr,
              double* area = nullptr);
// Bottom height (position.y - half_size.y), metres above the floor.
double bottom_height(const Object& o);

}  // namespace cofs
