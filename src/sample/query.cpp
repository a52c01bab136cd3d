// Object queries and the class heatmap (see query.h).
#include "sample/query.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/error.h"

namespace cofs {

SampleRequest query_request(const Layout& scene, const ObjectCondition& q) {
  SampleRequest r;
  r.floor = scene.floor;
  for (const auto& o : scene.objects)
    r.condition.objects.push_back(ObjectCondition::from_object(o));
  r.condition.objects.push_back(q);
  r.n_objects = static_cast<int>(r.condition.objects.size());
  return r;
}

namespace {

void check_query_scene(const Sampler& sampler, const Layout& scene) {
  if (scene.floor.empty()) throw InputError("scene: has no floor plan");
  const int max_objects = sampler.meta().config.max_objects;
  if (static_cast<int>(scene.objects.size()) + 1 > max_objects) {
    throw InputError("scene: has " + std::to_string(scene.objects.size()) +
                     " objects; with the query object that is more than the model's maximum of " +
                     std::to_string(max_objects));
  }
}

}  // namespace

std::vector<ClassProbability> query_classes(Sampler& sampler, const Layout& scene,
                                            const ObjectCondition& q) {
  check_query_scene(sampler, scene);
  return sampler.class_probabilities({query_request(scene, q)}).front();
}

HeatmapGrid class_heatmap(Sampler& sampler, const Layout& scene, const ObjectCondition& extra,
                          const HeatmapOptions& opts) {
  if (opts.grid < 4 || opts.grid > 256)
    throw InputError("grid must be in [4, 256], got " + std::to_string(opts.grid));
  if (opts.chunk < 1 || opts.chunk > 65536) {
    throw InputError("chunk must be in [1, 65536], got " + std::to_string(opts.chunk));
  }
  if (extra.values[kTx] || extra.values[kTz]) {
    throw InputError("the heatmap varies the position x, z: leave them free");
  }
  check_query_scene(sampler, scene);
  const Tokenizer& tok = sampler.tokenizer();
  HeatmapGrid g;
  g.classes = tok.object_types;
  // Square cells over the floor's bounding box; cells whose centre is off the floor (or
  // outside the model's position range) are skipped.
  const Bounds2 b = scene.floor.bounds();
  g.cell = std::max(b.width(), b.depth()) / opts.grid;
  g.nx = std::max(1, static_cast<int>(std::ceil(b.width() / g.cell - 1e-9)));
  g.nz = std::max(1, static_cast<int>(std::ceil(b.depth() / g.cell - 1e-9)));
  g.x0 = (b.min_x + b.max_x) / 2 - g.nx * g.cell / 2;
  g.z0 = (b.min_z + b.max_z) / 2 - g.nz * g.cell / 2;
  for (int iz = 0; iz < g.nz; ++iz) {
    for (int ix = 0; ix < g.nx; ++ix) {
      HeatCell hc;
      hc.x = g.x0 + (ix + 0.5) * g.cell;
      hc.z = g.z0 + (iz + 0.5) * g.cell;
      if (!scene.floor.contains({hc.x, hc.z})) continue;
      if (!tok.bounds.contains(kTx, static_cast<float>(hc.x)) ||
          !tok.bounds.contains(kTz, static_cast<float>(hc.z))) {
        ++g.out_of_range;
        continue;
      }
      g.cells.push_back(std::move(hc));
    }
  }
  if (g.cells.empty())
    throw InputError("scene: no grid point lies on the floor inside the model's range");

  const SampleRequest base = query_request(scene, extra);
  const size_t n_cls = tok.object_types.size();
  const size_t chunk = static_cast<size_t>(opts.chunk);
  for (size_t start = 0; start < g.cells.size(); start += chunk) {
    opts.deadline.check("computing the heatmap");
    const size_t end = std::min(g.cells.size(), start + chunk);
    std::vector<SampleRequest> reqs(end - start, base);
    for (size_t i = start; i < end; ++i) {
      ObjectCondition& q = reqs[i - start].condition.objects.back();
      q.values[kTx] = static_cast<float>(g.cells[i].x);
      q.values[kTz] = static_cast<float>(g.cells[i].z);
    }
    const auto probs = sampler.class_probabilities(reqs);
    for (size_t i = start; i < end; ++i) {
      HeatCell& hc = g.cells[i];
      hc.p.assign(n_cls, 0.0);
      for (const auto& cp : probs[i - start]) {
        const auto it = std::find(tok.object_types.begin(), tok.object_types.end(), cp.label);
        if (it != tok.object_types.end())
          hc.p[static_cast<size_t>(it - tok.object_types.begin())] = cp.probability;
      }
      hc.argmax = static_cast<size_t>(std::max_element(hc.p.begin(), hc.p.end()) - hc.p.begin());
    }
  }
  return g;
}

}  // namespace cofs
