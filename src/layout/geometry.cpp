#include "layout/geometry.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/constants.h"
#include "layout/boost_geometry.h"

namespace cofs {

Vec2 rotate_yaw(Vec2 l, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {c * l.x + s * l.z, -s * l.x + c * l.z};
}

Vec2 front_direction(double yaw) {
  return {std::sin(yaw), std::cos(yaw)};
}

Footprint footprint(Vec2 centre, double hx, double hz, double yaw) {
  // Local corners counter-clockwise in (x, z); a rotation keeps the orientation.
  const Vec2 local[4] = {{-hx, -hz}, {hx, -hz}, {hx, hz}, {-hx, hz}};
  Footprint f;
  for (int i = 0; i < 4; ++i) {
    const Vec2 r = rotate_yaw(local[i], yaw);
    f[static_cast<size_t>(i)] = {centre.x + r.x, centre.z + r.z};
  }
  return f;
}

Footprint footprint(const Object& o) {
  return footprint({o.position.x, o.position.z}, o.half_size.x, o.half_size.z, o.yaw);
}

double footprint_area(const Object& o) {
  return 4.0 * o.half_size.x * o.half_size.z;
}

double signed_area(const std::vector<Vec2>& ring) {
  double a = 0.0;
  const size_t n = ring.size();
  for (size_t i = 0; i < n; ++i) {
    const Vec2& p = ring[i];
    const Vec2& q = ring[(i + 1) % n];
    a += p.x * q.z - q.x * p.z;
  }
  return 0.5 * a;
}

namespace {

double cross(Vec2 o, Vec2 a, Vec2 b) {
  return (a.x - o.x) * (b.z - o.z) - (a.z - o.z) * (b.x - o.x);
}

// Sutherland-Hodgman: clips polygon `subject` by the convex CCW polygon `clip`.
std::vector<Vec2> clip_convex(std::vector<Vec2> subject, const Footprint& clip) {
  std::vector<Vec2> out;
  out.reserve(8);
  for (size_t e = 0; e < 4 && !subject.empty(); ++e) {
    const Vec2 a = clip[e];
    const Vec2 b = clip[(e + 1) % 4];
    out.clear();
    const size_t n = subject.size();
    for (size_t i = 0; i < n; ++i) {
      const Vec2 p = subject[i];
      const Vec2 q = subject[(i + 1) % n];
      const double cp = cross(a, b, p);
      const double cq = cross(a, b, q);
      if (cp >= 0) out.push_back(p);
      if ((cp >= 0) != (cq >= 0)) {
        const double t = cp / (cp - cq);
        out.push_back({p.x + t * (q.x - p.x), p.z + t * (q.z - p.z)});
      }
    }
    subject.swap(out);
  }
  return subject;
}

bool separated(const Footprint& a, const Footprint& b) {
  // Separating axis test on the edge normals of both rectangles.
  for (const Footprint* f : {&a, &b}) {
    for (size_t e = 0; e < 2; ++e) {
      const Vec2 p = (*f)[e];
      const Vec2 q = (*f)[e + 1];
      const Vec2 axis = {-(q.z - p.z), q.x - p.x};
      double amin = std::numeric_limits<double>::max(), amax = -amin;
      double bmin = amin, bmax = -amin;
      for (const auto& v : a) {
        const double d = v.x * axis.x + v.z * axis.z;
        amin = std::min(amin, d);
        amax = std::max(amax, d);
      }
      for (const auto& v : b) {
        const double d = v.x * axis.x + v.z * axis.z;
        bmin = std::min(bmin, d);
        bmax = std::max(bmax, d);
      }
      if (amax <= bmin || bmax <= amin) return true;
    }
  }
  return false;
}

}  // namespace

double overlap_area(const Footprint& a, const Footprint& b) {
  if (separated(a, b)) return 0.0;
  const std::vector<Vec2> clipped = clip_convex(std::vector<Vec2>(a.begin(), a.end()), b);
  return clipped.size() < 3 ? 0.0 : std::max(0.0, signed_area(clipped));
}

double overlap_area(const Object& a, const Object& b) {
  return overlap_area(footprint(a), footprint(b));
}

double vertical_overlap(const Object& a, const Object& b) {
  const double lo = std::max(a.position.y - a.half_size.y, b.position.y - b.half_size.y);
  const double hi = std::min(a.position.y + a.half_size.y, b.position.y + b.half_size.y);
  return std::max(0.0, hi - lo);
}

double outside_area(const Object& o, const FloorPlan& floor) {
  const Footprint f = footprint(o);
  const double total = footprint_area(o);
  if (floor.empty()) return total;
  bgx::Poly fp;
  for (const auto& v : f) fp.outer().emplace_back(v.x, v.z);
  bgx::MultiPoly inter;
  boost::geometry::intersection(fp, bgx::to_multi(floor), inter);
  return std::max(0.0, total - boost::geometry::area(inter));
}

namespace {

// Calls f(a, b) for every edge of every ring (outer rings and holes) of the floor.
template <typename F>
void for_each_boundary_edge(const FloorPlan& floor, F&& f) {
  auto ring = [&](const std::vector<Vec2>& r) {
    for (size_t i = 0; i < r.size(); ++i) f(r[i], r[(i + 1) % r.size()]);
  };
  for (const auto& poly : floor.polygons) {
    ring(poly.outer);
    for (const auto& h : poly.holes) ring(h);
  }
}

}  // namespace

double distance_to_boundary(const FloorPlan& floor, Vec2 p) {
  double best = std::numeric_limits<double>::infinity();
  for_each_boundary_edge(floor, [&](Vec2 a, Vec2 b) {
    const double dx = b.x - a.x, dz = b.z - a.z;
    const double len2 = dx * dx + dz * dz;
    double t = len2 > 0 ? ((p.x - a.x) * dx + (p.z - a.z) * dz) / len2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    const double ex = a.x + t * dx - p.x, ez = a.z + t * dz - p.z;
    best = std::min(best, std::sqrt(ex * ex + ez * ez));
  });
  return best;
}

double ray_distance_to_boundary(const FloorPlan& floor, Vec2 p, Vec2 dir) {
  double best = std::numeric_limits<double>::infinity();
  for_each_boundary_edge(floor, [&](Vec2 a, Vec2 b) {
    // p + t dir = a + u (b - a), t >= 0, u in [0, 1].
    const double ex = b.x - a.x, ez = b.z - a.z;
    const double den = dir.x * ez - dir.z * ex;
    if (std::abs(den) < 1e-12) return;  // parallel
    const double wx = a.x - p.x, wz = a.z - p.z;
    const double t = (wx * ez - wz * ex) / den;
    const double u = (wx * dir.z - wz * dir.x) / den;
    if (t >= 0 && u >= -1e-9 && u <= 1 + 1e-9) best = std::min(best, t);
  });
  return best;
}

bool back_faces_nearest_wall(const Object& o, const FloorPlan& floor, double tolerance) {
  const Vec2 c{o.position.x, o.position.z};
  if (floor.empty() || !floor.contains(c)) return false;
  const Vec2 front = front_direction(o.yaw);
  const Vec2 right{front.z, -front.x};  // local +x
  const double hz = o.half_size.z, hx = o.half_size.x;
  const double back_gap = ray_distance_to_boundary(floor, c, {-front.x, -front.z}) - hz;
  const double front_gap = ray_distance_to_boundary(floor, c, front) - hz;
  const double right_gap = ray_distance_to_boundary(floor, c, right) - hx;
  const double left_gap = ray_distance_to_boundary(floor, c, {-right.x, -right.z}) - hx;
  return back_gap <= std::min({front_gap, right_gap, left_gap}) + tolerance;
}

double yaw_off_walls(double yaw, const FloorPlan& floor) {
  constexpr double kQuarter = 0.5 * kPi;
  // Into (-pi/4, pi/4]: the offset of an angle from the nearest quarter turn.
  auto off_quarter = [&](double a) {
    double r = std::fmod(a, kQuarter);  // (-q, q)
    if (r > 0.5 * kQuarter) r -= kQuarter;
    if (r <= -0.5 * kQuarter) r += kQuarter;
    return r;
  };
  const double y = off_quarter(yaw);
  double best = 0.0, best_abs = std::numeric_limits<double>::infinity();
  for_each_boundary_edge(floor, [&](Vec2 a, Vec2 b) {
    const double dx = b.x - a.x, dz = b.z - a.z;
    if (dx * dx + dz * dz < kWallEdgeMin * kWallEdgeMin) return;
    // The yaw whose front runs along the edge: front_direction(w) = (sin w, cos w).
    const double d = off_quarter(y - off_quarter(std::atan2(dx, dz)));
    if (std::abs(d) < best_abs) best_abs = std::abs(d), best = d;
  });
  return best;
}

double outside_distance(const Object& o, const FloorPlan& floor) {
  double worst = 0.0;
  for (const auto& c : footprint(o)) {
    if (!floor.contains(c)) worst = std::max(worst, distance_to_boundary(floor, c));
  }
  return worst;
}

bool is_simple_ring(const std::vector<Vec2>& r) {
  const size_t n = r.size();
  if (n < 3) return false;
  auto orient = [](Vec2 a, Vec2 b, Vec2 c) {
    const double v = cross(a, b, c);
    return (v > 1e-12) - (v < -1e-12);
  };
  auto on_segment = [](Vec2 a, Vec2 b, Vec2 p) {
    return std::min(a.x, b.x) - 1e-12 <= p.x && p.x <= std::max(a.x, b.x) + 1e-12 &&
           std::min(a.z, b.z) - 1e-12 <= p.z && p.z <= std::max(a.z, b.z) + 1e-12;
  };
  auto intersects = [&](Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
    const int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a),
              o4 = orient(c, d, b);
    if (o1 != o2 && o3 != o4) return true;
    if (o1 == 0 && on_segment(a, b, c)) return true;
    if (o2 == 0 && on_segment(a, b, d)) return true;
    if (o3 == 0 && on_segment(c, d, a)) return true;
    if (o4 == 0 && on_segment(c, d, b)) return true;
    return false;
  };
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      if (j == i + 1 || (i == 0 && j == n - 1)) continue;  // adjacent edges share a vertex
      if (intersects(r[i], r[(i + 1) % n], r[j], r[(j + 1) % n])) return false;
    }
  }
  return true;
}

}  // namespace cofs
