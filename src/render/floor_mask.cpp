// Floor-mask rasterisation (exact scanline fill at pixel centres, or cairo coverage when
// antialiased) and the PIL-exact bilinear resize that turns ATISS's 256x256 room_layout
// into the 64x64 network input.
//
// Findings behind the conventions (sources read with the search tool):
//   - Camera and orientation: see floor_mask.h. Sources: ATISS scripts/utils.py
//     (scene_from_args, floor_plan_renderable), scripts/preprocess_data.py (room_mask =
//     render(...)[:, :, 0:1], saved both as room_layout and room_mask.png); pyrr
//     objects/matrix44.py (orthogonal_projection's swapped top/bottom) and matrix44.py
//     (create_look_at); simple-3dviz scenes.py (Scene.frame flipped since commit
//     8274be9, "Fix the save and load to be consistent", first released in v0.4.0).
//     An OpenGL rasteriser colours a pixel when its centre is inside a triangle, so the
//     binary mask samples pixel centres.
//   - 64x64 input: ATISS datasets/threed_front.py CachedThreedFront._get_room_layout does
//     Image.fromarray(room_layout[:, :, 0]).resize((64, 64), resample=Image.BILINEAR),
//     then np.asarray(img).astype(np.float32) / 255. PIL's BILINEAR is a separable
//     triangle filter with support 1 * max(in/out, 1) (Pillow libImaging/Resample.c:
//     precompute_coeffs, normalize_coeffs_8bpc with 22 precision bits, horizontal pass
//     into a uint8 image, then the vertical pass). resize_mask reproduces that exactly;
//     tests/render/floor_mask_test.cpp compares with a fixture written by Pillow 9.4.
//     (ATISS then rotates the 64x64 float mask with scipy.ndimage.rotate for its
//     augmentation; COFS rotates the floor plan itself and rasterises again.)
#include "render/floor_mask.h"
#include "render/cairo_util.h"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>

namespace cofs {

namespace {

struct Edge {
  double x0, z0, x1, z1;  // z0 < z1
};

// Edges of one polygon (outer ring and holes), horizontal ones dropped.
std::vector<Edge> polygon_edges(const Polygon& poly) {
  std::vector<Edge> edges;
  auto add_ring = [&](const std::vector<Vec2>& ring) {
    const size_t n = ring.size();
    for (size_t i = 0; i < n; ++i) {
      const Vec2 a = ring[i], b = ring[(i + 1) % n];
      if (a.z == b.z) continue;
      if (a.z < b.z) {
        edges.push_back({a.x, a.z, b.x, b.z});
      } else {
        edges.push_back({b.x, b.z, a.x, a.z});
      }
    }
  };
  add_ring(poly.outer);
  for (const auto& h : poly.holes) add_ring(h);
  return edges;
}

bool finite_floor(const FloorPlan& floor) {
  for (const auto& p : floor.polygons) {
    for (const auto& v : p.outer) {
      if (!std::isfinite(v.x) || !std::isfinite(v.z)) return false;
    }
    for (const auto& h : p.holes) {
      for (const auto& v : h) {
        if (!std::isfinite(v.x) || !std::isfinite(v.z)) return false;
      }
    }
  }
  return true;
}

void check_args(float room_side, int size) {
  if (!(room_side > 0.0f) || !std::isfinite(room_side)) {
    throw std::invalid_argument("floor mask: room_side must be > 0, got " +
                                std::to_string(room_side));
  }
  if (size <= 0 || size > 16384) {
    throw std::invalid_argument("floor mask: size must be in [1, 16384], got " +
                                std::to_string(size));
  }
}

// Even-odd scanline fill of each polygon at pixel centres, OR-ed over polygons.
void scanline_fill(const FloorPlan& floor, double side, int n, uint8_t* out) {
  const double px = 2.0 * side / n;
  std::vector<double> xs;
  for (const auto& poly : floor.polygons) {
    const std::vector<Edge> edges = polygon_edges(poly);
    if (edges.empty()) continue;
    double zmin = edges[0].z0, zmax = edges[0].z1;
    for (const auto& e : edges) {
      zmin = std::min(zmin, e.z0);
      zmax = std::max(zmax, e.z1);
    }
    // Rows whose centre z_c = -side + (r + 0.5) * px lies in [zmin, zmax).
    const int r0 = std::max(0, static_cast<int>(std::ceil((zmin + side) / px - 0.5)));
    const int r1 = std::min(n, static_cast<int>(std::ceil((zmax + side) / px - 0.5)));
    for (int r = r0; r < r1; ++r) {
      const double zc = -side + (r + 0.5) * px;
      xs.clear();
      for (const auto& e : edges) {
        // Half-open in z: a vertex on the scanline is counted once.
        if (e.z0 <= zc && zc < e.z1)
          xs.push_back(e.x0 + (zc - e.z0) * (e.x1 - e.x0) / (e.z1 - e.z0));
      }
      std::sort(xs.begin(), xs.end());
      uint8_t* row = out + static_cast<size_t>(r) * static_cast<size_t>(n);
      for (size_t k = 0; k + 1 < xs.size(); k += 2) {
        // Columns whose centre lies in [xs[k], xs[k+1]).
        const double a = std::ceil((xs[k] + side) / px - 0.5);
        const double b = std::ceil((xs[k + 1] + side) / px - 0.5);
        const int c0 = static_cast<int>(std::clamp(a, 0.0, static_cast<double>(n)));
        const int c1 = static_cast<int>(std::clamp(b, 0.0, static_cast<double>(n)));
        if (c1 > c0) std::fill(row + c0, row + c1, uint8_t{255});
      }
    }
  }
}

// Antialiased coverage with cairo on an A8 surface.
void cairo_fill(const FloorPlan& floor, double side, int n, uint8_t* out) {
  const CairoSurface surf_owner = make_image_surface(CAIRO_FORMAT_A8, n, n, "floor mask");
  const CairoContext cr_owner = make_context(surf_owner.get(), "floor mask");
  cairo_surface_t* surf = surf_owner.get();
  cairo_t* cr = cr_owner.get();
  cairo_scale(cr, n / (2.0 * side), n / (2.0 * side));
  cairo_translate(cr, side, side);
  cairo_set_antialias(cr, CAIRO_ANTIALIAS_BEST);
  cairo_set_fill_rule(cr, CAIRO_FILL_RULE_EVEN_ODD);
  cairo_set_source_rgba(cr, 0, 0, 0, 1);
  for (const auto& poly : floor.polygons) {
    cairo_ring_path(cr, poly.outer);
    for (const auto& h : poly.holes) cairo_ring_path(cr, h);
    cairo_fill(cr);
  }
  cairo_surface_flush(surf);
  const unsigned char* data = cairo_image_surface_get_data(surf);
  const int stride = cairo_image_surface_get_stride(surf);
  for (int r = 0; r < n; ++r) {
    std::copy(data + static_cast<size_t>(r) * static_cast<size_t>(stride),
              data + static_cast<size_t>(r) * static_cast<size_t>(stride) + n,
              out + static_cast<size_t>(r) * static_cast<size_t>(n));
  }
}

// PIL's resampling coefficients (Resample.c precompute_coeffs + normalize_coeffs_8bpc)
// for the triangle filter, as 22-bit fixed point.
constexpr int kPrecisionBits = 32 - 8 - 2;

inline uint8_t clip8(int32_t v) {
  if (v >= (int32_t{1} << kPrecisionBits << 8)) return 255;
  if (v <= 0) return 0;
  return static_cast<uint8_t>(v >> kPrecisionBits);
}

struct Coeffs {
  int in = 0, out = 0, ksize = 0;
  std::vector<int> bounds;    // (xmin, count) per output pixel
  std::vector<int32_t> k;     // out * ksize
  std::vector<uint8_t> full;  // per output pixel: the result when every tap reads 255
  // Windows [xmin, xmin + count) start and end non-decreasingly with the output pixel, so
  // the windows inside an input run [a, b) are the outputs [first_start_ge[a],
  // first_end_gt[b]). Both tables have in + 1 entries.
  std::vector<int> first_start_ge, first_end_gt;
};

Coeffs make_coeffs(int in_size, int out_size) {
  Coeffs c;
  c.in = in_size;
  c.out = out_size;
  const double scale = static_cast<double>(in_size) / out_size;
  const double filterscale = std::max(scale, 1.0);
  const double support = 1.0 * filterscale;
  c.ksize = static_cast<int>(std::ceil(support)) * 2 + 1;
  c.bounds.assign(static_cast<size_t>(out_size) * 2, 0);
  c.k.assign(static_cast<size_t>(out_size) * static_cast<size_t>(c.ksize), 0);
  std::vector<double> w(static_cast<size_t>(c.ksize));
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = (xx + 0.5) * scale;
    const double ss = 1.0 / filterscale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    xmax -= xmin;
    xmax = std::min(xmax, c.ksize);
    double ww = 0.0;
    for (int x = 0; x < xmax; ++x) {
      double t = std::abs((x + xmin - center + 0.5) * ss);
      const double v = t < 1.0 ? 1.0 - t : 0.0;
      w[static_cast<size_t>(x)] = v;
      ww += v;
    }
    for (int x = 0; x < xmax; ++x) {
      double v = w[static_cast<size_t>(x)];
      if (ww != 0.0) v /= ww;
      c.k[static_cast<size_t>(xx) * static_cast<size_t>(c.ksize) + static_cast<size_t>(x)] =
          static_cast<int32_t>(0.5 + v * (1 << kPrecisionBits));
    }
    c.bounds[static_cast<size_t>(xx) * 2] = xmin;
    c.bounds[static_cast<size_t>(xx) * 2 + 1] = xmax;
  }
  c.full.resize(static_cast<size_t>(out_size));
  for (int xx = 0; xx < out_size; ++xx) {
    int32_t ss = int32_t{1} << (kPrecisionBits - 1);
    for (int x = 0; x < c.bounds[static_cast<size_t>(xx) * 2 + 1]; ++x) {
      ss += 255 *
            c.k[static_cast<size_t>(xx) * static_cast<size_t>(c.ksize) + static_cast<size_t>(x)];
    }
    c.full[static_cast<size_t>(xx)] = clip8(ss);
  }
  c.first_start_ge.assign(static_cast<size_t>(in_size) + 1, out_size);
  c.first_end_gt.assign(static_cast<size_t>(in_size) + 1, out_size);
  for (int p = 0, xx = 0; p <= in_size; ++p) {
    while (xx < out_size && c.bounds[static_cast<size_t>(xx) * 2] < p) ++xx;
    c.first_start_ge[static_cast<size_t>(p)] = xx;
  }
  for (int p = 0, xx = 0; p <= in_size; ++p) {
    while (xx < out_size &&
           c.bounds[static_cast<size_t>(xx) * 2] + c.bounds[static_cast<size_t>(xx) * 2 + 1] <= p)
      ++xx;
    c.first_end_gt[static_cast<size_t>(p)] = xx;
  }
  return c;
}

const Coeffs& cached_coeffs(int in_size, int out_size) {
  // Two slots per thread: floor_mask_input uses one pair over and over.
  thread_local Coeffs slots[2];
  thread_local int next = 0;
  for (auto& s : slots) {
    if (s.in == in_size && s.out == out_size) return s;
  }
  Coeffs& s = slots[next];
  next = 1 - next;
  s = make_coeffs(in_size, out_size);
  return s;
}

// PIL's horizontal pass of one row. Binary masks are long runs of 0 and 255: every
// window inside a run of 0 gives 0 and inside a run of 255 gives Coeffs::full (the same
// fixed-point sum), so those are filled in bulk and only the windows across a value
// change need the multiply-adds. The result is identical to the plain loop.
void horizontal_row(const uint8_t* __restrict src, const Coeffs& c, uint8_t* __restrict dst) {
  constexpr int32_t kHalf = int32_t{1} << (kPrecisionBits - 1);
  const int n = c.in;
  const size_t ks = static_cast<size_t>(c.ksize);
  auto mac = [&](int xx) {
    const int xmin = c.bounds[static_cast<size_t>(xx) * 2],
              cnt = c.bounds[static_cast<size_t>(xx) * 2 + 1];
    const int32_t* k = c.k.data() + static_cast<size_t>(xx) * ks;
    int32_t ss = kHalf;
    for (int x = 0; x < cnt; ++x) ss += static_cast<int32_t>(src[xmin + x]) * k[x];
    dst[xx] = clip8(ss);
  };
  int next = 0;                   // outputs [0, next) are done
  auto run = [&](int a, int b) {  // src[a, b) holds one value
    const int lo = c.first_start_ge[static_cast<size_t>(a)],
              hi = c.first_end_gt[static_cast<size_t>(b)];
    if (lo >= hi) return;
    for (int xx = next; xx < lo; ++xx) mac(xx);  // these windows straddle a change
    const uint8_t v = src[a];
    if (v == 0) {
      std::memset(dst + lo, 0, static_cast<size_t>(hi - lo));
    } else if (v == 255) {
      std::memcpy(dst + lo, c.full.data() + lo, static_cast<size_t>(hi - lo));
    } else {
      for (int xx = lo; xx < hi; ++xx) mac(xx);
    }
    next = hi;
  };
  // Runs, found 8 bytes at a time: a byte differs from its left neighbour where the
  // word xor its one-byte shift is non-zero.
  int start = 0, i = 1;
  for (; i + 8 <= n; i += 8) {
    uint64_t w, left;
    std::memcpy(&w, src + i, 8);
    std::memcpy(&left, src + i - 1, 8);
    uint64_t d = w ^ left;
    while (d != 0) {
      const int p = i + __builtin_ctzll(d) / 8;
      run(start, p);
      start = p;
      d &= ~(uint64_t{0xFF} << (8 * (p - i)));
    }
  }
  for (; i < n; ++i) {
    if (src[i] != src[i - 1]) {
      run(start, i);
      start = i;
    }
  }
  run(start, n);
  for (int xx = next; xx < c.out; ++xx) mac(xx);
}

// PIL's vertical pass over the (in, out) uint8 image `tmp` into (out, out) floats / 255.
// Columns go in blocks of 64 through a local accumulator so that the inner loop
// vectorises (no aliasing between the accumulator and the rows).
void vertical_pass(const uint8_t* __restrict tmp, size_t uout, const int* bounds, const int32_t* kk,
                   size_t ks, float* __restrict res) {
  constexpr int32_t kHalf = int32_t{1} << (kPrecisionBits - 1);
  constexpr size_t kBlock = 64;
  for (size_t yy = 0; yy < uout; ++yy) {
    const int ymin = bounds[yy * 2], cnt = bounds[yy * 2 + 1];
    const int32_t* k = kk + yy * ks;
    for (size_t x0 = 0; x0 < uout; x0 += kBlock) {
      const size_t n = std::min(kBlock, uout - x0);
      int32_t acc[kBlock];
      for (size_t i = 0; i < kBlock; ++i) acc[i] = kHalf;
      for (int y = 0; y < cnt; ++y) {
        const uint8_t* row = tmp + static_cast<size_t>(ymin + y) * uout + x0;
        const int32_t w = k[y];
        for (size_t i = 0; i < n; ++i) acc[i] += static_cast<int32_t>(row[i]) * w;
      }
      for (size_t i = 0; i < n; ++i)
        res[yy * uout + x0 + i] = static_cast<float>(clip8(acc[i])) / 255.0f;
    }
  }
}

}  // namespace

std::vector<uint8_t> rasterize_floor_mask(const FloorPlan& floor, float room_side, int size,
                                          bool antialias) {
  check_args(room_side, size);
  std::vector<uint8_t> mask(static_cast<size_t>(size) * static_cast<size_t>(size), 0);
  if (floor.empty() || !finite_floor(floor)) return mask;
  if (antialias) {
    cairo_fill(floor, room_side, size, mask.data());
  } else {
    scanline_fill(floor, room_side, size, mask.data());
  }
  return mask;
}

std::vector<float> resize_mask(const std::vector<uint8_t>& mask, int in, int out) {
  if (in <= 0 || out <= 0 || in > 16384 || out > 16384) {
    throw std::invalid_argument("resize_mask: sizes must be in [1, 16384], got " +
                                std::to_string(in) + " -> " + std::to_string(out));
  }
  if (mask.size() != static_cast<size_t>(in) * static_cast<size_t>(in)) {
    throw std::invalid_argument("resize_mask: expected " + std::to_string(in) + "x" +
                                std::to_string(in) + " bytes, got " + std::to_string(mask.size()));
  }
  std::vector<float> result(static_cast<size_t>(out) * static_cast<size_t>(out));
  if (in == out) {  // PIL returns a copy
    for (size_t i = 0; i < mask.size(); ++i) result[i] = static_cast<float>(mask[i]) / 255.0f;
    return result;
  }
  const Coeffs& c = cached_coeffs(in, out);
  const size_t uin = static_cast<size_t>(in), uout = static_cast<size_t>(out);
  const size_t ks = static_cast<size_t>(c.ksize);
  const int* bounds = c.bounds.data();
  const int32_t* kk = c.k.data();
  // int32 accumulators as PIL's: 255 * 2^22 * (sum of weights ~ 1) < 2^31.
  // Horizontal pass: (in rows, out cols), rounded to uint8 as PIL's temporary image.
  thread_local std::vector<uint8_t> tmp_buf;
  tmp_buf.resize(uin * uout);
  uint8_t* tmp = tmp_buf.data();
  for (size_t y = 0; y < uin; ++y) horizontal_row(mask.data() + y * uin, c, tmp + y * uout);
  vertical_pass(tmp, uout, bounds, kk, ks, result.data());
  return result;
}

std::vector<float> floor_mask_input(const FloorPlan& floor, float room_side, int out) {
  return resize_mask(rasterize_floor_mask(floor, room_side, 256, false), 256, out);
}

}  // namespace cofs
