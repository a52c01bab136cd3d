// Object queries (paper, "Arbitrary Conditioning"): a partial object (only a position, or
// a class and a size, ...) is appended to a scene's complete objects and the model's
// predictive distribution of what is left open is read off: the class distribution at
// one point (query_classes), or p(class | x, z) over a grid of floor points, batched
// (class_heatmap; rendered by render/heatmap.h).
#pragma once

#include <vector>

#include "layout/condition.h"
#include "layout/layout.h"
#include "render/heatmap.h"
#include "sample/deadline.h"
#include "sample/sampler.h"

namespace cofs {

// The scene's objects, complete, then `query` last; n_objects = their count.
SampleRequest query_request(const Layout& scene, const ObjectCondition& query);

// Class distribution of the query object added to the scene, highest first. InputError
// when the scene has no floor or the model cannot take one more object.
std::vector<ClassProbability> query_classes(Sampler& sampler, const Layout& scene,
                                            const ObjectCondition& query);

struct HeatmapOptions {
  int grid = 48;  // cells along the floor's longer side, [4, 256]
  // Grid points per batched model call, [1, 65536]. Larger batches are slower per point on
  // a CPU (1862 points, one thread: 3.9 ms at 32-64, 7.0 at 512, 10.0 at 2048).
  int chunk = 64;
  Deadline deadline;  // checked before every batch (DeadlineExceeded); none by default
};

// p(class | x, z, the rest of `extra`) for every grid cell on the floor: `extra` may fix
// the query's class-independent attributes (size, yaw, y) but not x or z. InputError for
// bad options, a fixed x/z, or no grid point on the floor inside the model's range.
HeatmapGrid class_heatmap(Sampler& sampler, const Layout& scene, const ObjectCondition& extra,
                          const HeatmapOptions& opts);

}  // namespace cofs
