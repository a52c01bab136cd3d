// The shared plausibility tests (see the header).
#include "layout/plausibility.h"

#include <algorithm>
#include <cmath>

#include "core/constants.h"
#include "layout/room_type.h"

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

namespace {

// p in the local (x, z) frame of o.
Vec2 to_local(const Object& o, Vec2 p) {
  return rotate_yaw({p.x - o.position.x, p.z - o.position.z}, -o.yaw);
}

Vec2 centre(const Object& o) {
  return {o.position.x, o.position.z};
}

}  // namespace

double distance_to_box(const Object& o, Vec2 p) {
  const Vec2 l = to_local(o, p);
  const double dx = std::max(0.0, std::abs(l.x) - o.half_size.x);
  const double dz = std::max(0.0, std::abs(l.z) - o.half_size.z);
  return std::hypot(dx, dz);
}

Vec2 nearest_on_box(const Object& o, Vec2 p) {
  const Vec2 l = to_local(o, p);
  const Vec2 c = {
      std::clamp(l.x, -static_cast<double>(o.half_size.x), static_cast<double>(o.half_size.x)),
      std::clamp(l.z, -static_cast<double>(o.half_size.z), static_cast<double>(o.half_size.z))};
  const Vec2 w = rotate_yaw(c, o.yaw);
  return {o.position.x + w.x, o.position.z + w.z};
}

double facing_angle(const Object& o, Vec2 from, Vec2 to) {
  const Vec2 f = front_direction(o.yaw);
  const double dx = to.x - from.x, dz = to.z - from.z;
  const double len = std::hypot(dx, dz);
  if (len < 1e-9) return 0.0;
  const double c = std::clamp((f.x * dx + f.z * dz) / len, -1.0, 1.0);
  return rad_to_deg(std::acos(c));
}

bool against_wall(const Object& o, const FloorPlan& floor, double* worst) {
  double w = 0;
  for (double s : {-0.7, 0.0, 0.7}) {
    const Vec2 l = rotate_yaw({s * o.half_size.x, -static_cast<double>(o.half_size.z)}, o.yaw);
    w = std::max(w, distance_to_boundary(floor, {o.position.x + l.x, o.position.z + l.z}));
  }
  if (worst) *worst = w;
  if (w > kWallDistance) return false;
  const Vec2 b = rotate_yaw({0.0, -(o.half_size.z + kBehindProbe)}, o.yaw);
  return !floor.contains({o.position.x + b.x, o.position.z + b.z});
}

int table_of_chair(const Object& chair, const std::vector<Object>& objs) {
  int table = -1;
  double best = kChairReach;
  for (size_t j = 0; j < objs.size(); ++j) {
    if (&objs[j] == &chair || !is_table(objs[j].label)) continue;
    const double d = distance_to_box(objs[j], centre(chair));
    if (d <= best) {
      best = d;
      table = static_cast<int>(j);
    }
  }
  return table;
}

bool chair_at(const Object& chair, const Object& table) {
  return is_chair_table(table.label) && distance_to_box(table, centre(chair)) <= kChairReach;
}

double chair_table_angle(const Object& chair, const Object& table) {
  const Vec2 c = centre(chair);
  const Vec2 target = distance_to_box(table, c) < 1e-6 ? centre(table) : nearest_on_box(table, c);
  return facing_angle(chair, c, target);
}

bool nightstand_beside(const Object& nightstand, const Object& bed) {
  const Vec2 c = centre(nightstand);
  return distance_to_box(bed, c) <= kNightstandReach && to_local(bed, c).z <= 0.0;
}

bool lamp_height_ok(const Object& o) {
  if (!is_ceiling_object(o.label)) return true;
  const double top = o.position.y + o.half_size.y, bottom = o.position.y - o.half_size.y;
  const double min_bottom = o.label == "ceiling_lamp" ? kCeilingLampBottom : kPendantBottom;
  return top >= kLampTopLo && top <= kLampTopHi && bottom >= min_bottom;
}

bool seat_faces_tv(const Object& seat, const Object& tv) {
  return facing_angle(seat, centre(seat), centre(tv)) <= kTvAngle;
}

}  // namespace cofs
