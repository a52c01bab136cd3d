// The "what goes here?" heatmap: p(class | x, z) over a grid of floor points (computed by
// sample/query.h class_heatmap), and its render over the scene: a translucent colour
// ramp over the floor with a colour bar (one class), or the most likely class of each
// cell in the class colours with a legend (argmax). Same camera as render.h.
#pragma once

#include <string>
#include <vector>

#include "layout/layout.h"
#include "render/render.h"

namespace cofs {

struct HeatCell {
  double x = 0, z = 0;    // cell centre, centred frame (metres)
  std::vector<double> p;  // class probabilities, by class id
  size_t argmax = 0;      // most likely class id
};

// Square cells over the floor's bounding box; only cells whose centre is on the floor
// (and inside the model's position range) are in `cells`.
struct HeatmapGrid {
  double cell = 0;        // side, metres
  int nx = 0, nz = 0;     // grid size
  double x0 = 0, z0 = 0;  // corner of the grid (min x, min z), centred frame
  std::vector<HeatCell> cells;
  std::vector<std::string> classes;  // class id -> name
  int out_of_range = 0;              // floor cells skipped: outside the model's positions
};

// The scene render with the cells drawn over the floor. class_id >= 0: p(that class),
// the ramp spanning [pmin, pmax] of the grid (labelled on the bar); class_id < 0: the
// argmax class. size: the scene's pixels (the bar or legend widens the image); side:
// the half window in metres. InputError for an invalid scene or size.
Image render_heatmap(const Layout& scene, const HeatmapGrid& grid, int class_id, int size,
                     float side);

}  // namespace cofs
