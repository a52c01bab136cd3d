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
//   lamp_height    a ceiling or pendant lamp's top outside 2..4 m, or its bottom below
//                  1.8 m (ceiling lamp) / 1.2 m (pendant lamp)
// Ceiling objects (layout/room_type.h: is_ceiling_object) take part in none of the
// overlap and height tests. And the relation tests of the synthetic rules:
//   against a wall   three points of the back edge (at -70%, 0, +70% of its width) within
//                    0.15 m of the floor boundary, and the point 0.3 m behind the back
//                    outside the floor (so the back, not the front, is at the wall)
//   chair at table   a dining, plain or dressing chair has its centre within 0.5 m of the
//                    footprint of a table it is pulled up to (is_chair_table); a guard
//                    test only where the model can meet it (SamplingConfig::guard_chairs)
//   chair faces      a chair whose centre is within 0.5 m of a table's footprint faces
//                    the table's nearest point within 60 degrees
//   nightstand       within 0.6 m of a bed's footprint, beside its head half
//   TV watched       a TV stand is faced within 45 degrees by a sofa or bed (where the
//                    room has one)
#pragma once

#include <vector>

#include "layout/geometry.h"
#include "layout/layout.h"

namespace cofs {

inline constexpr double kOverlapArea = 0.01;     // m^2
inline constexpr double kOverlapShare = 0.05;    // of the smaller footprint
inline constexpr double kOutsideDistance = 0.1;  // m a footprint corner may leave the floor
inline constexpr double kOutsideShare = 0.1;     // of the footprint
inline constexpr double kFloating = 0.1;         // m of bottom above the floor
inline constexpr double kBelowFloor = 0.05;      // m of bottom below the floor
inline constexpr double kLampTopLo = 2.0, kLampTopHi = 4.0;              // m
inline constexpr double kCeilingLampBottom = 1.8, kPendantBottom = 1.2;  // m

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
// The lamp_height test of a ceiling object (is_ceiling_object); true for any other object.
bool lamp_height_ok(const Object& o);

inline constexpr double kWallDistance = 0.15;    // m from the back edge to the wall
inline constexpr double kBehindProbe = 0.3;      // m behind the back edge, outside the floor
inline constexpr double kChairReach = 0.5;       // m from a chair's centre to a table
inline constexpr double kChairAngle = 60.0;      // degrees a chair may face off its table
inline constexpr double kNightstandReach = 0.6;  // m from a nightstand's centre to the bed
inline constexpr double kTvAngle = 45.0;         // degrees a sofa or bed may face off a TV

// Distance from p to the footprint rectangle of o (0 inside), metres.
double distance_to_box(const Object& o, Vec2 p);
// The point of o's footprint nearest to p (p itself when inside).
Vec2 nearest_on_box(const Object& o, Vec2 p);
// Angle in degrees between the front of o and the direction from `from` to `to` (0 when
// they coincide).
double facing_angle(const Object& o, Vec2 from, Vec2 to);
// The against-a-wall test; `worst` (optional) gets the largest back-point distance to
// the floor boundary.
bool against_wall(const Object& o, const FloorPlan& floor, double* worst = nullptr);
// Among objs, the table (is_table) nearest to the chair's centre within kChairReach (an
// index into objs, the chair itself skipped by identity), or -1.
int table_of_chair(const Object& chair, const std::vector<Object>& objs);
// The chair-at-table test against one table: `table` is a table chairs are pulled up to
// (is_chair_table) and the chair's centre is within kChairReach of its footprint.
bool chair_at(const Object& chair, const Object& table);
// How many degrees the chair faces away from its table (towards the table's nearest
// point, or its centre when the chair stands inside it); the test: <= kChairAngle.
double chair_table_angle(const Object& chair, const Object& table);
// The nightstand test against one bed: within kNightstandReach of its footprint, on the
// head half (local z <= 0).
bool nightstand_beside(const Object& nightstand, const Object& bed);
// The TV test against one seat (a sofa or bed): its front faces the TV stand's centre
// within kTvAngle.
bool seat_faces_tv(const Object& seat, const Object& tv);

}  // namespace cofs
