#include "render/cairo_util.h"

#include <cairo-svg.h>

#include <stdexcept>

namespace cofs {

namespace {

cairo_status_t append_to_string(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

}  // namespace

void check_cairo(cairo_status_t st, const std::string& what) {
  if (st != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error(what + ": " + cairo_status_to_string(st));
}

CairoSurface make_image_surface(cairo_format_t format, int width, int height,
                                const std::string& what) {
  CairoSurface s(cairo_image_surface_create(format, width, height));
  check_cairo(cairo_surface_status(s.get()), what + ": cannot create a " + std::to_string(width) +
                                                 "x" + std::to_string(height) + " image surface");
  return s;
}

CairoSurface make_svg_surface(std::string* out, double width, double height,
                              const std::string& what) {
  CairoSurface s(cairo_svg_surface_create_for_stream(append_to_string, out, width, height));
  check_cairo(cairo_surface_status(s.get()), what + ": cannot create the SVG surface");
  cairo_svg_surface_restrict_to_version(s.get(), CAIRO_SVG_VERSION_1_1);
  return s;
}

CairoContext make_context(cairo_surface_t* surface, const std::string& what) {
  CairoContext c(cairo_create(surface));
  check_cairo(cairo_status(c.get()), what + ": cannot create a drawing context");
  return c;
}

void cairo_ring_path(cairo_t* cr, const std::vector<Vec2>& ring) {
  for (size_t i = 0; i < ring.size(); ++i) {
    if (i == 0) {
      cairo_move_to(cr, ring[i].x, ring[i].z);
    } else {
      cairo_line_to(cr, ring[i].x, ring[i].z);
    }
  }
  if (!ring.empty()) cairo_close_path(cr);
}

void cairo_floor_path(cairo_t* cr, const FloorPlan& floor) {
  for (const auto& p : floor.polygons) {
    cairo_ring_path(cr, p.outer);
    for (const auto& h : p.holes) cairo_ring_path(cr, h);
  }
}

std::string cairo_png_bytes(cairo_surface_t* surface, const char* what) {
  std::string bytes;
  const cairo_status_t st = cairo_surface_write_to_png_stream(surface, append_to_string, &bytes);
  check_cairo(st, what);
  return bytes;
}

}  // namespace cofs
