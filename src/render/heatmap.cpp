// Rendering the class heatmap over a scene (see heatmap.h). The drawing code is the one
// `cofs query --heatmap` had in apps/cofs/cmd_query.cpp.
#include "render/heatmap.h"

#include <cairo.h>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <stdexcept>

#include "render/cairo_util.h"

namespace cofs {

namespace {

struct Rgb {
  double r, g, b;
};

// A viridis-like ramp (t in [0, 1]).
Rgb ramp(double t) {
  static const Rgb stops[] = {{0.267, 0.005, 0.329},
                              {0.230, 0.322, 0.546},
                              {0.128, 0.567, 0.551},
                              {0.369, 0.789, 0.383},
                              {0.993, 0.906, 0.144}};
  t = std::clamp(t, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  const Rgb& a = stops[i];
  const Rgb& b = stops[i + 1];
  return {a.r + (b.r - a.r) * f, a.g + (b.g - a.g) * f, a.b + (b.b - a.b) * f};
}

}  // namespace

Image render_heatmap(const Layout& scene, const HeatmapGrid& grid, int class_id, int size,
                     float side) {
  const std::vector<HeatCell>& cells = grid.cells;
  const std::vector<std::string>& classes = grid.classes;
  const double cell = grid.cell;
  double pmin = 1, pmax = 0;
  if (class_id >= static_cast<int>(classes.size()))
    throw std::invalid_argument("render_heatmap: class id");
  for (const auto& hc : cells) {
    if (class_id < 0) break;
    const double p = hc.p.at(static_cast<size_t>(class_id));
    pmin = std::min(pmin, p);
    pmax = std::max(pmax, p);
  }
  if (pmin > pmax) pmin = pmax = 0;
  RenderOptions ro;
  ro.size = size;
  ro.room_side = side;
  ro.labels = false;
  ro.legend = false;
  const Image base = render_image(scene, ro);
  const bool argmax = class_id < 0;
  const double k = size / 768.0;
  const int bar = static_cast<int>(std::lround((argmax ? 230.0 : 150.0) * k));
  const int width = base.width + bar, height = base.height;
  const CairoSurface surf = make_image_surface(CAIRO_FORMAT_RGB24, width, height, "heatmap");
  {
    cairo_surface_flush(surf.get());
    unsigned char* data = cairo_image_surface_get_data(surf.get());
    const int stride = cairo_image_surface_get_stride(surf.get());
    for (int y = 0; y < height; ++y) {
      auto* row = reinterpret_cast<uint32_t*>(data + static_cast<ptrdiff_t>(y) * stride);
      for (int x = 0; x < width; ++x) {
        uint32_t c = 0xf7f7f5;
        if (x < base.width) {
          const uint8_t* p = &base.rgb[(static_cast<size_t>(y) * base.width + x) * 3];
          c = (uint32_t{p[0]} << 16) | (uint32_t{p[1]} << 8) | p[2];
        }
        row[x] = c;
      }
    }
    cairo_surface_mark_dirty(surf.get());
  }
  CairoContext cr = make_context(surf.get(), "heatmap");
  cairo_t* c = cr.get();
  // Cells, clipped to the floor, in metres.
  cairo_save(c);
  cairo_scale(c, size / (2.0 * side), size / (2.0 * side));
  cairo_translate(c, side, side);
  cairo_floor_path(c, scene.floor);
  cairo_set_fill_rule(c, CAIRO_FILL_RULE_EVEN_ODD);
  cairo_clip(c);
  for (const auto& hc : cells) {
    if (argmax) {
      const auto col = class_color(classes[hc.argmax]);
      cairo_set_source_rgba(c, col[0] / 255.0, col[1] / 255.0, col[2] / 255.0, 0.7);
    } else {
      const Rgb col =
          ramp(pmax > pmin ? (hc.p[static_cast<size_t>(class_id)] - pmin) / (pmax - pmin) : 1.0);
      cairo_set_source_rgba(c, col.r, col.g, col.b, 0.6);
    }
    // A hair larger than the cell so that neighbours leave no seams.
    cairo_rectangle(c, hc.x - cell / 2 - 1e-3, hc.z - cell / 2 - 1e-3, cell + 2e-3, cell + 2e-3);
    cairo_fill(c);
  }
  cairo_restore(c);

  // Colour bar or legend.
  cairo_select_font_face(c, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  const double fs = 15.0 * k;
  cairo_set_font_size(c, fs);
  cairo_set_source_rgb(c, 0.13, 0.13, 0.13);
  const double x0 = base.width + 14.0 * k;
  if (!argmax) {
    const std::string title = "p(" + classes[static_cast<size_t>(class_id)] + ")";
    cairo_move_to(c, x0, 28.0 * k);
    cairo_show_text(c, title.c_str());
    const double top = 48.0 * k, bottom = height - 48.0 * k, w = 28.0 * k;
    const int steps = 128;
    for (int i = 0; i < steps; ++i) {
      const Rgb col = ramp(1.0 - (i + 0.5) / steps);
      cairo_set_source_rgb(c, col.r, col.g, col.b);
      const double y = top + (bottom - top) * i / steps;
      cairo_rectangle(c, x0, y, w, (bottom - top) / steps + 0.5);
      cairo_fill(c);
    }
    cairo_set_source_rgb(c, 0.13, 0.13, 0.13);
    cairo_set_line_width(c, 1.0);
    cairo_rectangle(c, x0, top, w, bottom - top);
    cairo_stroke(c);
    for (int t = 0; t <= 4; ++t) {
      const double v = pmin + (pmax - pmin) * t / 4.0;
      const double y = bottom - (bottom - top) * t / 4.0;
      cairo_move_to(c, x0 + w, y);
      cairo_line_to(c, x0 + w + 5 * k, y);
      cairo_stroke(c);
      cairo_move_to(c, x0 + w + 8 * k, y + fs * 0.35);
      cairo_show_text(c, fmt::format("{:.3f}", v).c_str());
    }
  } else {
    cairo_move_to(c, x0, 28.0 * k);
    cairo_show_text(c, "most likely class");
    std::map<size_t, int> counts;
    for (const auto& hc : cells) counts[hc.argmax] += 1;
    std::vector<std::pair<size_t, int>> entries(counts.begin(), counts.end());
    std::sort(entries.begin(), entries.end(),
              [](const auto& a, const auto& b) { return a.second > b.second; });
    double y = 52.0 * k;
    for (const auto& [cls, n] : entries) {
      const auto col = class_color(classes[cls]);
      cairo_set_source_rgb(c, col[0] / 255.0, col[1] / 255.0, col[2] / 255.0);
      cairo_rectangle(c, x0, y - fs * 0.8, fs, fs);
      cairo_fill(c);
      cairo_set_source_rgb(c, 0.13, 0.13, 0.13);
      cairo_move_to(c, x0 + fs * 1.4, y);
      const std::string text =
          fmt::format("{} ({:.0f} %)", classes[cls], 100.0 * n / std::max<size_t>(1, cells.size()));
      cairo_show_text(c, text.c_str());
      y += fs * 1.5;
      if (y > height - fs) break;
    }
  }
  cr.reset();
  cairo_surface_flush(surf.get());
  Image out;
  out.width = width;
  out.height = height;
  out.rgb.resize(static_cast<size_t>(width) * height * 3);
  const unsigned char* data = cairo_image_surface_get_data(surf.get());
  const int stride = cairo_image_surface_get_stride(surf.get());
  for (int y = 0; y < height; ++y) {
    const auto* row = reinterpret_cast<const uint32_t*>(data + static_cast<ptrdiff_t>(y) * stride);
    for (int x = 0; x < width; ++x) {
      uint8_t* p = &out.rgb[(static_cast<size_t>(y) * width + x) * 3];
      p[0] = static_cast<uint8_t>((row[x] >> 16) & 0xff);
      p[1] = static_cast<uint8_t>((row[x] >> 8) & 0xff);
      p[2] = static_cast<uint8_t>(row[x] & 0xff);
    }
  }
  return out;
}

}  // namespace cofs
