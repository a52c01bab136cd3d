// Procedural floor plans of the synthetic dataset and fast queries on them.
//
// Sizes (metres, per side): bedroom 2.8-5.5, living room 3.5-11, dining room 3-10,
// library 2.5-5.5, each also within the room type's max_extent and render window. Shapes:
// mostly rectangles, then L-shapes (a large corner cut), corner notches (a small corner
// cut: a column or a closet shaft) and side notches (a recess in one wall). Every ring is
// centred on its bounding-box centre, as ATISS centres translations on the floor bbox.
#include "synth/room_shape.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace cofs::synth {

size_t pick_weighted(std::mt19937_64& rng, const std::vector<double>& weights) {
  double total = 0;
  for (double w : weights) total += std::max(0.0, w);
  if (!(total > 0)) return 0;
  double r = u01(rng) * total;
  for (size_t i = 0; i < weights.size(); ++i) {
    r -= std::max(0.0, weights[i]);
    if (r < 0) return i;
  }
  return weights.size() - 1;
}

namespace {

// Distance from p to segment ab.
double seg_dist(Vec2 p, Vec2 a, Vec2 b) {
  const double dx = b.x - a.x, dz = b.z - a.z;
  const double len2 = dx * dx + dz * dz;
  double t = len2 > 0 ? ((p.x - a.x) * dx + (p.z - a.z) * dz) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return std::hypot(a.x + t * dx - p.x, a.z + t * dz - p.z);
}

// True when segment ab enters the interior of the convex CCW quad f by more than eps.
bool segment_enters(Vec2 a, Vec2 b, const Footprint& f, double eps) {
  Vec2 axes[3] = {{f[1].x - f[0].x, f[1].z - f[0].z},
                  {f[2].x - f[1].x, f[2].z - f[1].z},
                  {-(b.z - a.z), b.x - a.x}};
  for (const Vec2& ax : axes) {
    const double len = std::hypot(ax.x, ax.z);
    if (len < 1e-12) continue;
    const double ux = ax.x / len, uz = ax.z / len;
    double qmin = std::numeric_limits<double>::max(), qmax = -qmin;
    for (const Vec2& v : f) {
      const double d = v.x * ux + v.z * uz;
      qmin = std::min(qmin, d);
      qmax = std::max(qmax, d);
    }
    const double da = a.x * ux + a.z * uz, db = b.x * ux + b.z * uz;
    const double smin = std::min(da, db), smax = std::max(da, db);
    if (smax <= qmin + eps || smin >= qmax - eps) return false;  // separated
  }
  return true;
}

bool point_in_ring(const std::vector<Vec2>& ring, Vec2 p) {
  bool in = false;
  const size_t n = ring.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const Vec2 a = ring[i], b = ring[j];
    if ((a.z > p.z) != (b.z > p.z)) {
      const double x = a.x + (p.z - a.z) / (b.z - a.z) * (b.x - a.x);
      if (p.x < x) in = !in;
    }
  }
  return in;
}

double round_cm(double v) {
  return std::round(v * 100.0) / 100.0;
}

struct SizeSpec {
  double long_lo, long_hi;            // longer side, triangular-ish between
  double short_lo;                    // shorter side at least
  double aspect_hi;                   // long / short at most
  double min_arm;                     // narrowest arm of an L-shape
  double notch_hi;                    // largest corner notch side
  std::vector<double> shape_weights;  // rectangle, L, corner notch, side notch
};

SizeSpec size_spec(const RoomType& rt) {
  if (rt.name == "livingroom") return {4.5, 11.0, 3.5, 2.2, 2.6, 1.6, {50, 28, 12, 10}};
  if (rt.name == "diningroom") return {3.6, 10.0, 3.0, 2.0, 2.4, 1.4, {55, 25, 10, 10}};
  if (rt.name == "library") return {3.0, 5.5, 2.5, 1.6, 2.0, 1.0, {65, 12, 13, 10}};
  return {3.3, 5.5, 2.8, 1.6, 2.2, 1.0, {65, 12, 13, 10}};  // bedroom and others
}

}  // namespace

bool RoomShape::contains(Vec2 p, double eps) const {
  if (point_in_ring(ring, p)) return true;
  const size_t n = ring.size();
  for (size_t i = 0; i < n; ++i) {
    if (seg_dist(p, ring[i], ring[(i + 1) % n]) <= eps) return true;
  }
  return false;
}

bool RoomShape::contains(const Footprint& f) const {
  const Vec2 c = {(f[0].x + f[1].x + f[2].x + f[3].x) / 4, (f[0].z + f[1].z + f[2].z + f[3].z) / 4};
  if (!point_in_ring(ring, c)) return false;
  for (const Wall& w : walls) {
    if (segment_enters(w.a, w.b, f, 1e-6)) return false;
  }
  // A corner beyond a wall that the wall segments do not cross (cannot happen for a
  // simple ring once the centre is inside, but cheap to rule out).
  for (const Vec2& v : f) {
    if (!contains(v, 1e-5)) return false;
  }
  return true;
}

double RoomShape::ray(Vec2 p, Vec2 d) const {
  double best = 1e9;
  for (const Wall& w : walls) {
    const Vec2 e = {w.b.x - w.a.x, w.b.z - w.a.z};
    const double den = d.x * e.z - d.z * e.x;
    if (std::abs(den) < 1e-12) continue;
    const Vec2 ap = {w.a.x - p.x, w.a.z - p.z};
    const double s = (ap.x * e.z - ap.z * e.x) / den;  // along the ray
    const double t = (ap.x * d.z - ap.z * d.x) / den;  // along the wall
    if (s > 1e-9 && t >= -1e-9 && t <= 1 + 1e-9) best = std::min(best, s);
  }
  return best;
}

RoomShape make_shape(std::vector<Vec2> ring, ShapeKind kind) {
  if (signed_area(ring) < 0) std::reverse(ring.begin(), ring.end());
  RoomShape s;
  s.kind = kind;
  double min_x = 1e300, max_x = -1e300, min_z = 1e300, max_z = -1e300;
  for (const Vec2& v : ring) {
    min_x = std::min(min_x, v.x);
    max_x = std::max(max_x, v.x);
    min_z = std::min(min_z, v.z);
    max_z = std::max(max_z, v.z);
  }
  const double cx = 0.5 * (min_x + max_x), cz = 0.5 * (min_z + max_z);
  for (Vec2& v : ring) v = {v.x - cx, v.z - cz};
  s.ring = ring;
  s.width = max_x - min_x;
  s.depth = max_z - min_z;
  const size_t n = ring.size();
  for (size_t i = 0; i < n; ++i) {
    Wall w;
    w.a = ring[i];
    w.b = ring[(i + 1) % n];
    w.length = std::hypot(w.b.x - w.a.x, w.b.z - w.a.z);
    w.dir = {(w.b.x - w.a.x) / w.length, (w.b.z - w.a.z) / w.length};
    w.normal = {-w.dir.z, w.dir.x};
    w.yaw = std::atan2(w.normal.x, w.normal.z);
    s.walls.push_back(w);
  }
  // Largest axis-aligned rectangle with sides on vertex coordinates.
  std::vector<double> xs, zs;
  for (const Vec2& v : ring) {
    xs.push_back(v.x);
    zs.push_back(v.z);
  }
  std::sort(xs.begin(), xs.end());
  xs.erase(
      std::unique(xs.begin(), xs.end(), [](double a, double b) { return std::abs(a - b) < 1e-9; }),
      xs.end());
  std::sort(zs.begin(), zs.end());
  zs.erase(
      std::unique(zs.begin(), zs.end(), [](double a, double b) { return std::abs(a - b) < 1e-9; }),
      zs.end());
  double best = -1;
  for (size_t i = 0; i < xs.size(); ++i) {
    for (size_t j = i + 1; j < xs.size(); ++j) {
      for (size_t k = 0; k < zs.size(); ++k) {
        for (size_t l = k + 1; l < zs.size(); ++l) {
          const double a = (xs[j] - xs[i]) * (zs[l] - zs[k]);
          if (a <= best) continue;
          const Vec2 c = {0.5 * (xs[i] + xs[j]), 0.5 * (zs[k] + zs[l])};
          const Footprint f = footprint(c, 0.5 * (xs[j] - xs[i]), 0.5 * (zs[l] - zs[k]), 0.0);
          if (!s.contains(f)) continue;
          best = a;
          s.main_centre = c;
          s.main_hx = 0.5 * (xs[j] - xs[i]);
          s.main_hz = 0.5 * (zs[l] - zs[k]);
        }
      }
    }
  }
  return s;
}

RoomShape random_shape(const RoomType& rt, std::mt19937_64& rng) {
  const SizeSpec sp = size_spec(rt);
  const double limit = std::min<double>(rt.max_extent, 2.0 * rt.room_side - 0.2);
  const double long_hi = std::min(sp.long_hi, limit);
  // Triangular-ish: the mean of two uniforms.
  double L = 0.5 * (uniform(rng, sp.long_lo, long_hi) + uniform(rng, sp.long_lo, long_hi));
  double S = L / uniform(rng, 1.0, sp.aspect_hi);
  S = std::clamp(S, sp.short_lo, L);
  L = round_cm(L);
  S = round_cm(S);
  double W = L, D = S;
  if (chance(rng, 0.5)) std::swap(W, D);

  auto kind = static_cast<ShapeKind>(pick_weighted(rng, sp.shape_weights));
  // A cut needs room for it: fall back to a rectangle for small rooms.
  if (kind == ShapeKind::kLShape && std::min(W, D) < 2 * sp.min_arm - 0.3)
    kind = ShapeKind::kCornerNotch;

  std::vector<Vec2> ring;
  if (kind == ShapeKind::kRectangle) {
    ring = {{0, 0}, {W, 0}, {W, D}, {0, D}};
  } else if (kind == ShapeKind::kLShape || kind == ShapeKind::kCornerNotch) {
    double cw, cd;
    if (kind == ShapeKind::kLShape) {
      // L-shapes have a bigger bounding box than the rectangle drawn, so the floor area
      // stays realistic.
      W = round_cm(std::min(limit, W * uniform(rng, 1.05, 1.25)));
      D = round_cm(std::min(limit, D * uniform(rng, 1.05, 1.25)));
      cw = round_cm(std::min(uniform(rng, 0.25, 0.5) * W, W - sp.min_arm));
      cd = round_cm(std::min(uniform(rng, 0.25, 0.5) * D, D - sp.min_arm));
      if (cw < 0.6 || cd < 0.6) {
        cw = std::max(cw, 0.6);
        cd = std::max(cd, 0.6);
      }
    } else {
      cw = round_cm(uniform(rng, 0.3, std::min(sp.notch_hi, 0.3 * W)));
      cd = round_cm(uniform(rng, 0.3, std::min(sp.notch_hi, 0.3 * D)));
    }
    // Canonical cut at the (W, D) corner.
    ring = {{0, 0}, {W, 0}, {W, D - cd}, {W - cw, D - cd}, {W - cw, D}, {0, D}};
  } else {
    // A recess in the top wall (z = D).
    const double nw = round_cm(uniform(rng, 0.6, std::max(0.61, std::min(2.0, 0.45 * W))));
    const double nd = round_cm(uniform(rng, 0.2, std::min(0.7, 0.2 * D)));
    const double x0 = round_cm(uniform(rng, 0.4, std::max(0.41, W - nw - 0.4)));
    ring = {{0, 0}, {W, 0}, {W, D}, {x0 + nw, D}, {x0 + nw, D - nd}, {x0, D - nd}, {x0, D}, {0, D}};
  }
  // Random orientation of the cut: mirror in x and z, and transpose.
  const bool mx = chance(rng, 0.5), mz = chance(rng, 0.5), tr = chance(rng, 0.5);
  for (Vec2& v : ring) {
    if (mx) v.x = W - v.x;
    if (mz) v.z = D - v.z;
    if (tr) std::swap(v.x, v.z);
  }
  return make_shape(std::move(ring), kind);
}

}  // namespace cofs::synth
