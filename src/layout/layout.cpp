#include "layout/layout.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <string>

#include "core/constants.h"
#include "core/error.h"
#include "layout/boost_geometry.h"
#include "layout/geometry.h"

namespace cofs {

namespace {

bool finite2(Vec2 p) {
  return std::isfinite(p.x) && std::isfinite(p.z);
}

// True if every point lies on the line through the first point and the point farthest
// from it (within 1e-9 of that distance).
bool is_collinear(const std::vector<Vec2>& r) {
  size_t far = 0;
  double far_d = 0.0;
  for (size_t i = 1; i < r.size(); ++i) {
    const double d = std::hypot(r[i].x - r[0].x, r[i].z - r[0].z);
    if (d > far_d) {
      far = i;
      far_d = d;
    }
  }
  if (far_d == 0.0) return true;
  for (const auto& p : r) {
    const double cr = (r[far].x - r[0].x) * (p.z - r[0].z) - (r[far].z - r[0].z) * (p.x - r[0].x);
    if (std::abs(cr) / far_d > 1e-9) return false;
  }
  return true;
}

// Drops repeated and collinear points of an open ring.
std::vector<Vec2> clean_ring(const std::vector<Vec2>& in) {
  std::vector<Vec2> r;
  for (const auto& p : in) {
    if (r.empty() || std::hypot(p.x - r.back().x, p.z - r.back().z) > 1e-9) r.push_back(p);
  }
  while (r.size() > 1 && std::hypot(r.front().x - r.back().x, r.front().z - r.back().z) <= 1e-9) {
    r.pop_back();
  }
  bool changed = true;
  while (changed && r.size() > 3) {
    changed = false;
    for (size_t i = 0; i < r.size(); ++i) {
      const Vec2 a = r[(i + r.size() - 1) % r.size()], b = r[i], c = r[(i + 1) % r.size()];
      const double cr = (b.x - a.x) * (c.z - a.z) - (b.z - a.z) * (c.x - a.x);
      if (std::abs(cr) < 1e-9) {
        r.erase(r.begin() + static_cast<long>(i));
        changed = true;
        break;
      }
    }
  }
  return r;
}

bool point_in_triangle(Vec2 p, Vec2 a, Vec2 b, Vec2 c) {
  auto cr = [](Vec2 o, Vec2 u, Vec2 v) {
    return (u.x - o.x) * (v.z - o.z) - (u.z - o.z) * (v.x - o.x);
  };
  return cr(a, b, p) >= -1e-12 && cr(b, c, p) >= -1e-12 && cr(c, a, p) >= -1e-12;
}

bool segments_cross(Vec2 a, Vec2 b, Vec2 c, Vec2 d) {
  auto cr = [](Vec2 o, Vec2 u, Vec2 v) {
    return (u.x - o.x) * (v.z - o.z) - (u.z - o.z) * (v.x - o.x);
  };
  const double d1 = cr(a, b, c), d2 = cr(a, b, d), d3 = cr(c, d, a), d4 = cr(c, d, b);
  return ((d1 > 1e-12 && d2 < -1e-12) || (d1 < -1e-12 && d2 > 1e-12)) &&
         ((d3 > 1e-12 && d4 < -1e-12) || (d3 < -1e-12 && d4 > 1e-12));
}

// Merges each (clockwise) hole into the (counter-clockwise) outer ring through a
// bridge edge to a visible outer vertex, giving one weakly simple ring.
std::vector<Vec2> bridge_holes(std::vector<Vec2> outer,
                               const std::vector<std::vector<Vec2>>& holes) {
  for (auto hole : holes) {
    if (signed_area(hole) > 0) std::reverse(hole.begin(), hole.end());
    // Rightmost hole vertex.
    size_t hi = 0;
    for (size_t i = 1; i < hole.size(); ++i) {
      if (hole[i].x > hole[hi].x) hi = i;
    }
    const Vec2 h = hole[hi];
    size_t best = outer.size();
    double best_d = 1e300;
    for (size_t j = 0; j < outer.size(); ++j) {
      const double d = std::hypot(outer[j].x - h.x, outer[j].z - h.z);
      if (d >= best_d) continue;
      bool blocked = false;
      for (size_t k = 0; k < outer.size() && !blocked; ++k) {
        blocked = segments_cross(h, outer[j], outer[k], outer[(k + 1) % outer.size()]);
      }
      for (size_t k = 0; k < hole.size() && !blocked; ++k) {
        blocked = segments_cross(h, outer[j], hole[k], hole[(k + 1) % hole.size()]);
      }
      if (!blocked) {
        best = j;
        best_d = d;
      }
    }
    if (best == outer.size()) throw InputError("floor plan: cannot triangulate a hole");
    std::vector<Vec2> merged(outer.begin(), outer.begin() + static_cast<long>(best) + 1);
    for (size_t k = 0; k <= hole.size(); ++k) merged.push_back(hole[(hi + k) % hole.size()]);
    merged.insert(merged.end(), outer.begin() + static_cast<long>(best), outer.end());
    outer.swap(merged);
  }
  return outer;
}

// Ear clipping of a counter-clockwise ring; appends index triples into `ring`.
std::vector<std::array<size_t, 3>> ear_clip(const std::vector<Vec2>& ring) {
  std::vector<std::array<size_t, 3>> tris;
  std::vector<size_t> idx(ring.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  size_t guard = 0;
  while (idx.size() > 3 && guard < 10 * ring.size() * ring.size() + 100) {
    ++guard;
    bool clipped = false;
    for (size_t i = 0; i < idx.size(); ++i) {
      const size_t ia = idx[(i + idx.size() - 1) % idx.size()], ib = idx[i],
                   ic = idx[(i + 1) % idx.size()];
      const Vec2 a = ring[ia], b = ring[ib], c = ring[ic];
      const double cr = (b.x - a.x) * (c.z - a.z) - (b.z - a.z) * (c.x - a.x);
      if (cr <= 1e-12) continue;  // reflex or degenerate
      bool contains = false;
      for (size_t k : idx) {
        if (k == ia || k == ib || k == ic) continue;
        const Vec2 p = ring[k];
        if ((p.x == a.x && p.z == a.z) || (p.x == b.x && p.z == b.z) || (p.x == c.x && p.z == c.z))
          continue;
        if (point_in_triangle(p, a, b, c)) {
          contains = true;
          break;
        }
      }
      if (contains) continue;
      tris.push_back({ia, ib, ic});
      idx.erase(idx.begin() + static_cast<long>(i));
      clipped = true;
      break;
    }
    if (!clipped) break;
  }
  if (idx.size() == 3) tris.push_back({idx[0], idx[1], idx[2]});
  return tris;
}

}  // namespace

float wrap_angle(float a) {
  if (!std::isfinite(a)) return a;
  double x = std::fmod(static_cast<double>(a) + kPi, 2.0 * kPi);
  if (x < 0) x += 2.0 * kPi;
  return static_cast<float>(x - kPi);
}

double FloorPlan::area() const {
  return boost::geometry::area(bgx::to_multi(*this));
}

Bounds2 FloorPlan::bounds() const {
  Bounds2 b{1e300, 1e300, -1e300, -1e300};
  for (const auto& p : polygons) {
    for (const auto& v : p.outer) {
      b.min_x = std::min(b.min_x, v.x);
      b.min_z = std::min(b.min_z, v.z);
      b.max_x = std::max(b.max_x, v.x);
      b.max_z = std::max(b.max_z, v.z);
    }
  }
  if (polygons.empty()) b = {};
  return b;
}

bool FloorPlan::contains(Vec2 p) const {
  const bgx::Point pt(p.x, p.z);
  for (const auto& poly : polygons) {
    if (boost::geometry::covered_by(pt, bgx::to_poly(poly))) return true;
  }
  return false;
}

FloorPlan FloorPlan::from_points(const std::vector<Vec2>& points, Vec3 centroid) {
  if (points.size() < 3) {
    throw InputError("floor plan: needs at least 3 points, got " + std::to_string(points.size()));
  }
  for (size_t i = 0; i < points.size(); ++i) {
    if (!finite2(points[i])) {
      throw InputError("floor plan: point " + std::to_string(i) + " is not finite");
    }
  }
  std::vector<Vec2> ring = clean_ring(points);
  // Collinear points have zero area; a bowtie can too (its lobes cancel), but it is
  // reported as what it is: self-intersecting.
  if (ring.size() < 3 || is_collinear(ring)) throw InputError("floor plan: polygon has zero area");
  if (!is_simple_ring(ring)) throw InputError("floor plan: polygon is self-intersecting");
  if (std::abs(signed_area(ring)) < 1e-6) throw InputError("floor plan: polygon has zero area");
  if (signed_area(ring) < 0) std::reverse(ring.begin(), ring.end());
  FloorPlan f;
  f.polygons.push_back({std::move(ring), {}});
  f.centroid = centroid;
  return f;
}

namespace {

// Boundary of a triangle mesh: directed edges of counter-clockwise triangles whose
// reverse edge is not in the mesh, chained into rings (outer rings counter-clockwise,
// holes clockwise). Exact for a proper mesh (shared vertices, no overlaps); returns
// false when the edges do not chain or the area does not match the triangles', so the
// caller can fall back to a polygon union.
bool rings_from_mesh(const std::vector<Vec2>& pts, const std::vector<std::array<size_t, 3>>& tris,
                     double tri_area, std::vector<Polygon>& out) {
  std::map<std::pair<size_t, size_t>, int> edges;
  for (const auto& t : tris) {
    for (int e = 0; e < 3; ++e) {
      const size_t u = t[static_cast<size_t>(e)], v = t[static_cast<size_t>((e + 1) % 3)];
      auto rev = edges.find({v, u});
      if (rev != edges.end()) {
        if (--rev->second == 0) edges.erase(rev);
      } else {
        edges[{u, v}] += 1;
      }
    }
  }
  std::multimap<size_t, size_t> next;
  for (const auto& [e, n] : edges) {
    if (n != 1) return false;  // overlapping triangles
    next.emplace(e.first, e.second);
  }
  std::vector<std::vector<Vec2>> rings;
  while (!next.empty()) {
    auto it = next.begin();
    const size_t start = it->first;
    size_t cur = it->second;
    next.erase(it);
    std::vector<Vec2> ring = {pts[start]};
    size_t guard = 0;
    while (cur != start) {
      ring.push_back(pts[cur]);
      auto nx = next.find(cur);
      if (nx == next.end() || ++guard > pts.size() + 1) return false;
      const size_t to = nx->second;
      next.erase(nx);
      cur = to;
    }
    ring = clean_ring(ring);
    if (ring.size() >= 3 && std::abs(signed_area(ring)) > 1e-10) rings.push_back(std::move(ring));
  }
  std::vector<Polygon> polys;
  std::vector<std::vector<Vec2>> holes;
  for (auto& r : rings) {
    if (signed_area(r) > 0) {
      polys.push_back({std::move(r), {}});
    } else {
      holes.push_back(std::move(r));
    }
  }
  for (auto& h : holes) {
    bool placed = false;
    for (auto& p : polys) {
      bgx::Poly outer;
      outer.outer() = bgx::to_ring(p.outer);
      boost::geometry::correct(outer);
      if (boost::geometry::covered_by(bgx::Point(h[0].x, h[0].z), outer)) {
        p.holes.push_back(std::move(h));
        placed = true;
        break;
      }
    }
    if (!placed) return false;
  }
  double area = 0;
  for (const auto& p : polys) {
    area += signed_area(p.outer);
    for (const auto& h : p.holes) area += signed_area(h);
  }
  if (polys.empty() || std::abs(area - tri_area) > 1e-6 + 1e-4 * tri_area) return false;
  if (polys.size() > 1) {
    // Pieces meeting along T-junctions come out as separate rings: merge what touches.
    bgx::MultiPoly acc;
    for (const auto& p : polys) {
      bgx::MultiPoly merged_next;
      boost::geometry::union_(acc, bgx::to_poly(p), merged_next);
      acc.swap(merged_next);
    }
    polys.clear();
    for (auto& p : bgx::from_multi(acc)) {
      p.outer = clean_ring(p.outer);
      for (auto& h : p.holes) h = clean_ring(h);
      if (p.outer.size() >= 3) polys.push_back(std::move(p));
    }
    double merged = 0;
    for (const auto& p : polys) merged += std::abs(boost::geometry::area(bgx::to_poly(p)));
    if (polys.empty() || std::abs(merged - tri_area) > 1e-6 + 1e-4 * tri_area) return false;
  }
  out = std::move(polys);
  return true;
}

}  // namespace

FloorPlan FloorPlan::from_triangles(const std::vector<std::array<double, 3>>& vertices,
                                    const std::vector<std::array<int64_t, 3>>& faces,
                                    Vec3 centroid) {
  for (size_t i = 0; i < vertices.size(); ++i) {
    for (double v : vertices[i]) {
      if (!std::isfinite(v)) {
        throw InputError("floor_plan_vertices: vertex " + std::to_string(i) + " is not finite");
      }
    }
  }
  // Vertices at the same place (0.1 mm grid, world coordinates) are one vertex, so that
  // meshes concatenated from several floor pieces share their edges.
  std::map<std::pair<long long, long long>, size_t> ids;
  std::vector<Vec2> pts;
  std::vector<size_t> id_of(vertices.size());
  for (size_t i = 0; i < vertices.size(); ++i) {
    const auto key =
        std::make_pair(std::llround(vertices[i][0] * 1e4), std::llround(vertices[i][2] * 1e4));
    auto [it, fresh] = ids.emplace(key, pts.size());
    if (fresh) {
      pts.push_back({static_cast<double>(key.first) / 1e4 - centroid.x,
                     static_cast<double>(key.second) / 1e4 - centroid.z});
    }
    id_of[i] = it->second;
  }
  std::vector<std::array<size_t, 3>> tris;
  double tri_area = 0;
  for (size_t f = 0; f < faces.size(); ++f) {
    std::array<size_t, 3> t{};
    for (size_t c = 0; c < 3; ++c) {
      const int64_t k = faces[f][c];
      if (k < 0 || k >= static_cast<int64_t>(vertices.size())) {
        throw InputError("floor_plan_faces: face " + std::to_string(f) + " has index " +
                         std::to_string(k) + " outside [0, " + std::to_string(vertices.size()) +
                         ")");
      }
      t[c] = id_of[static_cast<size_t>(k)];
    }
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) continue;
    double a = signed_area({pts[t[0]], pts[t[1]], pts[t[2]]});
    if (std::abs(a) < 1e-10) continue;  // degenerate triangle
    if (a < 0) {
      std::swap(t[1], t[2]);
      a = -a;
    }
    tri_area += a;
    tris.push_back(t);
  }
  if (tris.empty()) throw InputError("floor plan: the floor triangles have no area");
  FloorPlan out;
  out.centroid = centroid;
  if (rings_from_mesh(pts, tris, tri_area, out.polygons)) return out;

  // Not a proper mesh (overlapping or T-junctioned triangles): union of the triangles.
  bgx::MultiPoly acc;
  for (const auto& t : tris) {
    bgx::Poly p;
    p.outer() = bgx::to_ring({pts[t[0]], pts[t[1]], pts[t[2]]});
    bgx::MultiPoly next;
    boost::geometry::union_(acc, p, next);
    acc.swap(next);
  }
  for (auto& poly : bgx::from_multi(acc)) {
    poly.outer = clean_ring(poly.outer);
    for (auto& h : poly.holes) h = clean_ring(h);
    if (poly.outer.size() >= 3) out.polygons.push_back(std::move(poly));
  }
  if (out.polygons.empty()) throw InputError("floor plan: the floor triangles have no area");
  return out;
}

void FloorPlan::to_triangles(std::vector<std::array<double, 3>>& vertices,
                             std::vector<std::array<int64_t, 3>>& faces) const {
  vertices.clear();
  faces.clear();
  for (const auto& poly : polygons) {
    std::vector<Vec2> ring = poly.outer;
    if (signed_area(ring) < 0) std::reverse(ring.begin(), ring.end());
    if (!poly.holes.empty()) ring = bridge_holes(ring, poly.holes);
    const int64_t base = static_cast<int64_t>(vertices.size());
    for (const auto& v : ring) vertices.push_back({v.x + centroid.x, centroid.y, v.z + centroid.z});
    for (const auto& t : ear_clip(ring)) {
      faces.push_back({base + static_cast<int64_t>(t[0]), base + static_cast<int64_t>(t[1]),
                       base + static_cast<int64_t>(t[2])});
    }
  }
}

FloorPlan FloorPlan::rotated(double angle) const {
  FloorPlan out = *this;
  for (auto& poly : out.polygons) {
    for (auto& v : poly.outer) v = rotate_yaw(v, angle);
    for (auto& h : poly.holes) {
      for (auto& v : h) v = rotate_yaw(v, angle);
    }
  }
  return out;
}

const char* attr_name(int attr) {
  static const char* const names[kNumAttrs] = {"tx", "ty", "tz", "sx", "sy", "sz", "yaw"};
  return attr >= 0 && attr < kNumAttrs ? names[attr] : "?";
}

const char* attr_field(int attr) {
  static const char* const names[kNumAttrs] = {
      "position.x", "position.y", "position.z", "half_size.x", "half_size.y", "half_size.z", "yaw"};
  return attr >= 0 && attr < kNumAttrs ? names[attr] : "?";
}

AttrValues attr_values(const Object& o) {
  return {o.position.x,  o.position.y,  o.position.z, o.half_size.x,
          o.half_size.y, o.half_size.z, o.yaw};
}

void set_attr_values(Object& o, const AttrValues& v) {
  o.position = {v[kTx], v[kTy], v[kTz]};
  o.half_size = {v[kSx], v[kSy], v[kSz]};
  o.yaw = v[kYaw];
}

void validate_layout(const Layout& layout) {
  for (size_t i = 0; i < layout.objects.size(); ++i) {
    const Object& o = layout.objects[i];
    const std::string where = "object " + std::to_string(i) + " (" + o.label + ")";
    if (o.label.empty()) throw InputError("object " + std::to_string(i) + ": empty class label");
    const AttrValues vals = attr_values(o);
    for (int k = 0; k < kNumAttrs; ++k) {
      const float v = vals[static_cast<size_t>(k)];
      if (!std::isfinite(v))
        throw InputError(where + ": " + attr_field(k) + " is not finite (" + std::to_string(v) +
                         ")");
      if (k >= kSx && k <= kSz && !(v > 0.0f)) {
        throw InputError(where + ": " + attr_field(k) + " must be > 0, got " + std::to_string(v));
      }
    }
  }
  for (const auto& p : layout.floor.polygons) {
    for (const auto& v : p.outer) {
      if (!finite2(v)) throw InputError("floor plan: a vertex is not finite");
    }
  }
}

}  // namespace cofs
