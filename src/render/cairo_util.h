// Small cairo helpers shared by everything that draws (renders, floor masks, heatmaps,
// plots, evaluation figures): the floor plan as a path, and PNG encoding to memory (so
// that files can be written atomically).
#pragma once

#include <cairo.h>

#include <string>
#include <vector>

#include "layout/layout.h"

namespace cofs {

// Adds the ring (x -> cairo x, z -> cairo y) as a closed sub-path.
void cairo_ring_path(cairo_t* cr, const std::vector<Vec2>& ring);
// Adds every polygon of the floor (outer rings and holes) as sub-paths.
void cairo_floor_path(cairo_t* cr, const FloorPlan& floor);
// PNG bytes of a surface; throws std::runtime_error naming `what` on a cairo error.
std::string cairo_png_bytes(cairo_surface_t* surface, const char* what = "PNG encoding");

}  // namespace cofs
