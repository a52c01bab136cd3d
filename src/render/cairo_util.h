// Small cairo helpers shared by everything that draws (renders, floor masks, heatmaps,
// plots, evaluation figures): owning handles for surfaces and contexts (created with
// their status checked), the floor plan as a path, and PNG encoding to memory (so that
// files can be written atomically).
#pragma once

#include <cairo.h>

#include <memory>
#include <string>
#include <vector>

#include "layout/layout.h"

namespace cofs {

struct CairoSurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct CairoContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};
using CairoSurface = std::unique_ptr<cairo_surface_t, CairoSurfaceDeleter>;
using CairoContext = std::unique_ptr<cairo_t, CairoContextDeleter>;

// Throws std::runtime_error "<what>: <cairo's message>" unless `st` is success.
void check_cairo(cairo_status_t st, const std::string& what);
// An image surface of width x height; throws naming `what` when cairo cannot make it.
CairoSurface make_image_surface(cairo_format_t format, int width, int height,
                                const std::string& what);
// An SVG 1.1 surface that appends its bytes to *out (which must outlive the surface).
CairoSurface make_svg_surface(std::string* out, double width, double height,
                              const std::string& what);
// A drawing context on `surface`; throws naming `what` on failure.
CairoContext make_context(cairo_surface_t* surface, const std::string& what);

// Adds the ring (x -> cairo x, z -> cairo y) as a closed sub-path.
void cairo_ring_path(cairo_t* cr, const std::vector<Vec2>& ring);
// Adds every polygon of the floor (outer rings and holes) as sub-paths.
void cairo_floor_path(cairo_t* cr, const FloorPlan& floor);
// PNG bytes of a surface; throws std::runtime_error naming `what` on a cairo error.
std::string cairo_png_bytes(cairo_surface_t* surface, const char* what = "PNG encoding");

}  // namespace cofs
