// Editing a layout with the model: resample some attributes of some objects conditioned
// on everything else (the editor's "resample the selection", `cofs complete`), and
// outlier detection and repair (paper, "Outlier Detection"): rank the objects by their
// pseudo-log-likelihood (Sampler::object_scores), lowest first, and resample the worst.
//
// Resampling uses the supplement's "sampling trick": the objects that are kept whole go
// first in the request's condition, the partially fixed ones after them and the free
// ones last, so the sampler copies the prefix and only decodes the masked tokens; the
// result is put back in the scene's object order.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "layout/condition.h"
#include "layout/layout.h"
#include "sample/sampler.h"

namespace cofs {

// Which of an object's 8 tokens are free (resampled), in token order: class, tx, ty, tz,
// sx, sy, sz, yaw. The rest keep their values exactly.
using TokenMask = std::array<bool, 8>;

// Attribute names -> tokens: "class", "position" (tx ty tz), "size" (sx sy sz), "yaw",
// "all". An unknown name is an InputError naming `where` and the name.
TokenMask token_mask_of(const std::vector<std::string>& attributes, const std::string& where);
// The same for a comma-separated list ("class,position"); at least one name.
TokenMask parse_token_mask(const std::string& text, const std::string& where);
// The complement: the tokens a list of locked attributes leaves free.
TokenMask free_tokens_of_locks(const std::vector<std::string>& locked, const std::string& where);

// Token groups of a score: class, position (tx+ty+tz), size (sx+sy+sz), yaw (nats).
std::array<double, 4> score_groups(const ObjectScore& s);
// Scores sorted lowest log-likelihood first (stable).
std::vector<ObjectScore> rank_scores(std::vector<ObjectScore> scores);

struct ObjectEdit {
  int index = 0;     // object of the scene
  TokenMask free{};  // its tokens to resample
};

struct ResampleRequest {
  std::vector<ObjectEdit> edits;     // objects of the scene to (partly) resample
  std::vector<ObjectCondition> add;  // new objects, any attributes fixed
  int add_free = 0;                  // new objects with nothing fixed
  int n = 1;                         // layouts (one batched pass)
};

// n layouts: the scene's objects in order (edited ones resampled where free, every other
// one exactly as given), then `add`, then the free new objects. The floor, room type,
// scene_id and centroid are the scene's. InputError for an index outside the scene, the
// same object edited twice, or more objects than the model takes.
std::vector<Layout> resample_objects(Sampler& sampler, const Layout& scene,
                                     const ResampleRequest& req, const SamplingConfig& cfg,
                                     SampleStats* stats = nullptr);

struct OutlierFix {
  int index = 0;  // the object resampled (the worst)
  Object before, after;
  double before_log_likelihood = 0, after_log_likelihood = 0;
  int after_rank = 0;                        // its rank in the fixed scene (0 = least likely)
  double scene_before = 0, scene_after = 0;  // sums of the object pseudo-log-likelihoods
  Layout fixed;
  std::vector<ObjectScore> ranked_after;
  SampleStats stats;
};

// Resamples the free tokens of the least likely object of `ranked` (rank_scores of the
// scene's object_scores): `candidates` samples in one batch, the one whose object is most
// likely is kept, back at its index.
OutlierFix fix_worst_object(Sampler& sampler, const Layout& scene,
                            const std::vector<ObjectScore>& ranked, const TokenMask& free,
                            int candidates, const SamplingConfig& cfg);

}  // namespace cofs
