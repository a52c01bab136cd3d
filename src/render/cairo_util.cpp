#include "render/cairo_util.h"

#include <stdexcept>

namespace cofs {

namespace {

cairo_status_t append_to_string(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

}  // namespace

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
  if (st != CAIRO_STATUS_SUCCESS) {
    throw std::runtime_error(std::string(what) + ": " + cairo_status_to_string(st));
  }
  return bytes;
}

}  // namespace cofs
