// Private to src/layout: Boost.Geometry models matching our types (open, counter-
// clockwise rings in (x, z)) and conversions. Not included by public headers.
#pragma once

#include <boost/geometry.hpp>
#include <boost/geometry/geometries/multi_polygon.hpp>
#include <boost/geometry/geometries/point_xy.hpp>
#include <boost/geometry/geometries/polygon.hpp>

#include "layout/layout.h"

namespace cofs::bgx {

namespace bg = boost::geometry;
using Point = bg::model::d2::point_xy<double>;
using Poly = bg::model::polygon<Point, /*ClockWise=*/false, /*Closed=*/false>;
using MultiPoly = bg::model::multi_polygon<Poly>;
using Ring = Poly::ring_type;

inline Ring to_ring(const std::vector<Vec2>& pts) {
  Ring r;
  r.reserve(pts.size());
  for (const auto& p : pts) r.emplace_back(p.x, p.z);
  return r;
}

inline std::vector<Vec2> from_ring(const Ring& r) {
  std::vector<Vec2> pts;
  pts.reserve(r.size());
  for (const auto& p : r) pts.push_back({p.x(), p.y()});
  return pts;
}

inline Poly to_poly(const Polygon& p) {
  Poly out;
  out.outer() = to_ring(p.outer);
  for (const auto& h : p.holes) out.inners().push_back(to_ring(h));
  bg::correct(out);
  return out;
}

inline MultiPoly to_multi(const FloorPlan& f) {
  MultiPoly m;
  for (const auto& p : f.polygons) m.push_back(to_poly(p));
  return m;
}

inline std::vector<Polygon> from_multi(const MultiPoly& m) {
  std::vector<Polygon> out;
  for (const auto& p : m) {
    Polygon q;
    q.outer = from_ring(p.outer());
    for (const auto& h : p.inners()) q.holes.push_back(from_ring(h));
    out.push_back(std::move(q));
  }
  return out;
}

}  // namespace cofs::bgx
