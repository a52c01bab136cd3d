// Resampling objects and fixing outliers (see outliers.h).
#include "sample/outliers.h"

#include <algorithm>
#include <set>
#include <sstream>

#include "core/error.h"

namespace cofs {

TokenMask token_mask_of(const std::vector<std::string>& attributes, const std::string& where) {
  TokenMask m{};
  for (const auto& a : attributes) {
    if (a == "class") {
      m[0] = true;
    } else if (a == "position") {
      m[1] = m[2] = m[3] = true;
    } else if (a == "size") {
      m[4] = m[5] = m[6] = true;
    } else if (a == "yaw") {
      m[7] = true;
    } else if (a == "all") {
      m.fill(true);
    } else {
      throw InputError(where + ": unknown attribute '" + a +
                       "' (use class, position, size, yaw, all)");
    }
  }
  return m;
}

TokenMask parse_token_mask(const std::string& text, const std::string& where) {
  std::vector<std::string> items;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (!item.empty()) items.push_back(item);
  }
  if (items.empty()) throw InputError(where + ": give at least one of class, position, size, yaw");
  return token_mask_of(items, where);
}

TokenMask free_tokens_of_locks(const std::vector<std::string>& locked, const std::string& where) {
  TokenMask m = token_mask_of(locked, where);
  for (auto& b : m) b = !b;
  return m;
}

std::array<double, 4> score_groups(const ObjectScore& s) {
  const auto& t = s.token_log_likelihood;
  return {t[0], t[1] + t[2] + t[3], t[4] + t[5] + t[6], t[7]};
}

std::vector<ObjectScore> rank_scores(std::vector<ObjectScore> s) {
  std::stable_sort(s.begin(), s.end(), [](const auto& a, const auto& b) {
    return a.log_likelihood < b.log_likelihood;
  });
  return s;
}

std::vector<Layout> resample_objects(Sampler& sampler, const Layout& scene,
                                     const ResampleRequest& req, const SamplingConfig& cfg,
                                     SampleStats* stats) {
  const int k = static_cast<int>(scene.objects.size());
  if (req.n < 1) throw InputError("n must be >= 1, got " + std::to_string(req.n));
  if (req.add_free < 0) throw InputError("add must be >= 0, got " + std::to_string(req.add_free));
  std::vector<const TokenMask*> free_of(static_cast<size_t>(k), nullptr);
  for (const auto& e : req.edits) {
    if (e.index < 0 || e.index >= k) {
      throw InputError("object index " + std::to_string(e.index) + " is outside the scene's " +
                       std::to_string(k) + " objects");
    }
    if (free_of[static_cast<size_t>(e.index)]) {
      throw InputError("object " + std::to_string(e.index) + " is edited twice");
    }
    free_of[static_cast<size_t>(e.index)] = &e.free;
  }
  const int total = k + static_cast<int>(req.add.size()) + req.add_free;
  const int max_objects = sampler.meta().config.max_objects;
  if (total > max_objects) {
    throw InputError("the layout would have " + std::to_string(total) +
                     " objects, more than the model's maximum of " + std::to_string(max_objects));
  }
  // Sequence order: whole objects, then partially fixed ones, then added ones; `order[s]`
  // is the output index of sequence position s.
  SampleRequest r;
  r.floor = scene.floor;
  r.n_objects = total;
  std::vector<int> order;
  std::vector<ObjectCondition> partial;
  std::vector<int> partial_index;
  for (int i = 0; i < k; ++i) {
    ObjectCondition c = ObjectCondition::from_object(scene.objects[static_cast<size_t>(i)]);
    const TokenMask* f = free_of[static_cast<size_t>(i)];
    if (!f || std::none_of(f->begin(), f->end(), [](bool b) { return b; })) {
      r.condition.objects.push_back(c);
      order.push_back(i);
      continue;
    }
    if ((*f)[0]) c.label.reset();
    for (size_t t = 1; t < 8; ++t) {
      if ((*f)[t]) c.values[t - 1].reset();
    }
    partial.push_back(c);
    partial_index.push_back(i);
  }
  for (size_t p = 0; p < partial.size(); ++p) {
    r.condition.objects.push_back(partial[p]);
    order.push_back(partial_index[p]);
  }
  for (size_t a = 0; a < req.add.size(); ++a) {
    r.condition.objects.push_back(req.add[a]);
    order.push_back(k + static_cast<int>(a));
  }
  for (int a = 0; a < req.add_free; ++a) order.push_back(k + static_cast<int>(req.add.size()) + a);

  const std::vector<SampleRequest> reqs(static_cast<size_t>(req.n), r);
  std::vector<Layout> sampled = sampler.sample(reqs, cfg, stats);
  std::vector<Layout> out;
  out.reserve(sampled.size());
  for (auto& l : sampled) {
    Layout o = scene;
    o.objects.assign(static_cast<size_t>(total), Object{});
    for (size_t s = 0; s < l.objects.size() && s < order.size(); ++s) {
      o.objects[static_cast<size_t>(order[s])] = l.objects[s];
    }
    out.push_back(std::move(o));
  }
  return out;
}

OutlierFix fix_worst_object(Sampler& sampler, const Layout& scene,
                            const std::vector<ObjectScore>& ranked, const TokenMask& free,
                            int candidates, const SamplingConfig& cfg) {
  if (ranked.empty()) throw InputError("the scene has no objects to fix");
  if (candidates < 1 || candidates > 1024) {
    throw InputError("candidates must be in [1, 1024], got " + std::to_string(candidates));
  }
  OutlierFix f;
  f.index = ranked.front().index;
  f.before = scene.objects.at(static_cast<size_t>(f.index));
  f.before_log_likelihood = ranked.front().log_likelihood;
  ResampleRequest rr;
  rr.edits.push_back({f.index, free});
  rr.n = candidates;
  const std::vector<Layout> layouts = resample_objects(sampler, scene, rr, cfg, &f.stats);
  // Keep the candidate whose resampled object is most likely.
  double best = -1e300;
  for (const auto& l : layouts) {
    const double ll = sampler.object_scores(l, {f.index}).front().log_likelihood;
    if (ll > best) {
      best = ll;
      f.fixed = l;
    }
  }
  f.after = f.fixed.objects[static_cast<size_t>(f.index)];
  f.ranked_after = rank_scores(sampler.object_scores(f.fixed));
  for (const auto& s : ranked) f.scene_before += s.log_likelihood;
  for (size_t i = 0; i < f.ranked_after.size(); ++i) {
    f.scene_after += f.ranked_after[i].log_likelihood;
    if (f.ranked_after[i].index == f.index) {
      f.after_log_likelihood = f.ranked_after[i].log_likelihood;
      f.after_rank = static_cast<int>(i);
    }
  }
  return f;
}

}  // namespace cofs
