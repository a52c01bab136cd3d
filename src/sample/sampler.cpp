#include "sample/sampler.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include "core/constants.h"
#include "core/error.h"
#include "layout/geometry.h"
#include "layout/plausibility.h"
#include "layout/room_type.h"
#include "model/angle_fit.h"
#include "model/mixture.h"

namespace cofs {

namespace {

constexpr int kT = kTokensPerObject;

// Requests as tensors: classes/values of S (fixed tokens set), which tokens are fixed,
// and the floor masks. Padding objects (j >= k_b) count as fixed.
struct Prepared {
  int64_t b = 0, k = 0;
  std::vector<int> counts;
  std::vector<uint8_t> fixed;  // (B, K, 8) host
  torch::Tensor floor;         // (B, 1, m, m)
  torch::Tensor cls;           // (B, K) long
  torch::Tensor val;           // (B, K, 7) float
  bool is_fixed(int64_t bi, int64_t j, int64_t r) const {
    return fixed[static_cast<size_t>((bi * k + j) * kT + r)] != 0;
  }
};

}  // namespace

Refresh parse_refresh(const std::string& s) {
  if (s == "token") return Refresh::kToken;
  if (s == "object") return Refresh::kObject;
  if (s == "once") return Refresh::kOnce;
  throw InputError("--refresh must be token, object or once, got '" + s + "'");
}

const char* refresh_name(Refresh r) {
  switch (r) {
    case Refresh::kToken:
      return "token";
    case Refresh::kObject:
      return "object";
    case Refresh::kOnce:
      return "once";
  }
  return "?";
}

std::optional<bool> parse_guard_choice(const std::string& s, const std::string& what) {
  if (s == "model") return std::nullopt;
  if (s == "on") return true;
  if (s == "off") return false;
  throw InputError(what + ": expected model, on or off, got '" + s + "'");
}

const char* guard_choice_name(const std::optional<bool>& c) {
  if (!c) return "model";
  return *c ? "on" : "off";
}

void SamplingConfig::validate() const {
  if (!(temperature > 0.0 && temperature <= 10.0)) {
    throw InputError("temperature must be in (0, 10], got " + std::to_string(temperature));
  }
  if (max_retries < 0 || max_retries > 100) {
    throw InputError("max-retries must be in [0, 100], got " + std::to_string(max_retries));
  }
  if (!(snap_yaw_deg >= 0.0 && snap_yaw_deg < 45.0)) {
    throw InputError("snap-yaw must be in [0, 45) degrees, got " + std::to_string(snap_yaw_deg));
  }
}

SampleStats& SampleStats::operator+=(const SampleStats& o) {
  layouts += o.layouts;
  objects += o.objects;
  retries += o.retries;
  for (int t = 0; t < kGuardTests; ++t) retries_by_test[t] += o.retries_by_test[t];
  unresolved += o.unresolved;
  dropped += o.dropped;
  redrawn += o.redrawn;
  snapped += o.snapped;
  tables_added += o.tables_added;
  classes_redrawn += o.classes_redrawn;
  for (const auto& [label, n] : o.classes_redrawn_by_label) classes_redrawn_by_label[label] += n;
  encoder_runs += o.encoder_runs;
  decoder_runs += o.decoder_runs;
  seconds += o.seconds;
  return *this;
}

Sampler::Sampler(LoadedModel& model, torch::Device device)
    : model_(model), device_(device), tok_{model.meta.tokenizer()} {
  model_.model->eval();
}

int Sampler::resolve_count(const SampleRequest& r, std::mt19937_64& rng,
                           const std::string& where) const {
  const int max_k = model_.meta.config.max_objects;
  const int given = static_cast<int>(r.condition.objects.size());
  int k = r.n_objects > 0 ? r.n_objects : r.condition.n_objects;
  if (k == 0) {
    const auto& h = model_.meta.object_counts;
    std::vector<double> w(h.begin(), h.end());
    for (int i = 0; i < static_cast<int>(w.size()) && i < given; ++i) w[static_cast<size_t>(i)] = 0;
    double total = 0;
    for (double x : w) total += x;
    k = total > 0 ? static_cast<int>(std::discrete_distribution<int>(w.begin(), w.end())(rng))
                  : std::max(given, 1);
    k = std::max(k, given);
  }
  if (k < 1) throw InputError(where + ": the number of objects must be >= 1");
  if (k > max_k) {
    throw InputError(where + ": " + std::to_string(k) +
                     " objects requested, the model handles at most " + std::to_string(max_k));
  }
  if (given > k) {
    throw InputError(where + ": the condition lists " + std::to_string(given) +
                     " objects but only " + std::to_string(k) + " are to be generated");
  }
  if (!r.condition.room_type.empty() &&
      room_type(r.condition.room_type).name != model_.meta.room_type) {
    throw InputError(where + ": condition is for room type " + r.condition.room_type +
                     ", the model for " + model_.meta.room_type);
  }
  if (r.floor.empty()) throw InputError(where + ": no floor plan");
  return k;
}

namespace {

Prepared prepare(const std::vector<SampleRequest>& reqs, const std::vector<int>& counts,
                 const Tokenizer& tok, const ModelConfig& mc, const torch::Device& device) {
  Prepared p;
  p.b = static_cast<int64_t>(reqs.size());
  p.counts = counts;
  p.k = 1;
  for (int c : counts) p.k = std::max<int64_t>(p.k, c);
  p.fixed.assign(static_cast<size_t>(p.b * p.k * kT), 1);
  const int64_t m = mc.mask_size;
  auto floor = torch::zeros({p.b, 1, m, m});
  auto cls = torch::zeros({p.b, p.k}, torch::kLong);
  auto val = torch::zeros({p.b, p.k, kNumAttrs});
  auto* fl = floor.data_ptr<float>();
  auto* cl = cls.data_ptr<int64_t>();
  auto* va = val.data_ptr<float>();
  for (int64_t bi = 0; bi < p.b; ++bi) {
    const SampleRequest& r = reqs[static_cast<size_t>(bi)];
    const std::string where = "request " + std::to_string(bi);
    const std::vector<float> mask = tok.encode_floor(r.floor);
    std::copy(mask.begin(), mask.end(), fl + bi * m * m);
    for (int64_t j = 0; j < counts[static_cast<size_t>(bi)]; ++j) {
      for (int64_t t = 0; t < kT; ++t) p.fixed[static_cast<size_t>((bi * p.k + j) * kT + t)] = 0;
      if (j >= static_cast<int64_t>(r.condition.objects.size())) continue;
      const ObjectCondition& oc = r.condition.objects[static_cast<size_t>(j)];
      const std::string ow = where + ": objects[" + std::to_string(j) + "]";
      if (oc.label) {
        const auto it = std::find(tok.object_types.begin(), tok.object_types.end(), *oc.label);
        if (it == tok.object_types.end()) {
          throw InputError(ow + ".class: unknown class '" + *oc.label + "' for this " + "model");
        }
        cl[bi * p.k + j] = it - tok.object_types.begin();
        p.fixed[static_cast<size_t>((bi * p.k + j) * kT)] = 1;
      }
      for (int a = 0; a < kNumAttrs; ++a) {
        const auto& v = oc.values[static_cast<size_t>(a)];
        if (!v) continue;
        if (!std::isfinite(*v)) throw InputError(ow + "." + attr_field(a) + " is not finite");
        const float tol = a == kYaw ? 1e-3f
                                    : 1e-4f + 1e-3f * (tok.bounds.hi[static_cast<size_t>(a)] -
                                                       tok.bounds.lo[static_cast<size_t>(a)]);
        if (!tok.bounds.contains(a, *v, tol)) {
          throw InputError(ow + "." + attr_field(a) + " = " + std::to_string(*v) +
                           " is outside the model's range [" +
                           std::to_string(tok.bounds.lo[static_cast<size_t>(a)]) + ", " +
                           std::to_string(tok.bounds.hi[static_cast<size_t>(a)]) + "]");
        }
        va[(bi * p.k + j) * kNumAttrs + a] = tok.bounds.normalize(a, *v);
        p.fixed[static_cast<size_t>((bi * p.k + j) * kT + 1 + a)] = 1;
      }
    }
  }
  p.floor = floor.to(device);
  p.cls = cls.to(device);
  p.val = val.to(device);
  return p;
}

torch::Tensor fixed_tensor(const Prepared& p, const torch::Device& device) {
  auto f = torch::from_blob(const_cast<uint8_t*>(p.fixed.data()), {p.b, p.k, kT}, torch::kUInt8);
  return f.to(torch::kBool).to(device);
}

// Do two objects collide? The rule of the evaluation's physical_stats (eval/metrics.h):
// footprints of floor objects that overlap by more than collision_area collide whatever
// their heights (a check in 3D let objects sampled at a wrong height through: dining
// rooms kept 12% colliding rooms with nothing reported unresolved); with guard_rules
// also above the rules checker's overlap_limit (layout/plausibility.h).
bool collides(const Object& a, const Object& b, const SamplingConfig& cfg) {
  if (is_ceiling_object(a.label) || is_ceiling_object(b.label)) return false;
  const double area = overlap_area(a, b);
  return area > cfg.collision_area || (cfg.guard_rules && area > overlap_limit(a, b));
}

bool is_seat(const std::string& label) {
  return is_sofa(label) || is_bed(label);
}

// Whether one of objs[0..n) satisfies pred.
template <class Pred>
bool any_before(const std::vector<Object>& objs, size_t n, Pred pred) {
  return std::any_of(objs.begin(), objs.begin() + static_cast<std::ptrdiff_t>(n), pred);
}

// The earlier objects of objs (indices) whose relation test object j, the last, fails: a
// chair near the table j that faces away from it; a nightstand drawn before any bed that
// is beside neither an earlier bed nor the bed j; a TV stand drawn before any seat that
// neither an earlier seat nor the seat j faces. The guard resamples j for them; a room's
// lone key piece (its bed, sofa or table) that fails them after the retries makes them
// leave instead, as it does with the free objects it collides with.
std::vector<size_t> relation_partners_failed(const std::vector<Object>& objs, size_t j) {
  const Object& o = objs[j];
  std::vector<size_t> failed;
  for (size_t i = 0; i < j; ++i) {
    const Object& e = objs[i];
    bool fails = false;
    if (is_table(o.label) && is_chair(e.label)) {
      fails =
          table_of_chair(e, objs) == static_cast<int>(j) && chair_table_angle(e, o) > kChairAngle;
    } else if (is_bed(o.label) && e.label == "nightstand") {
      fails = !nightstand_beside(e, o) && !any_before(objs, j, [&](const Object& bed) {
        return is_bed(bed.label) && nightstand_beside(e, bed);
      });
    } else if (is_seat(o.label) && e.label == "tv_stand") {
      fails = !seat_faces_tv(o, e) && !any_before(objs, j, [&](const Object& seat) {
        return is_seat(seat.label) && seat_faces_tv(seat, e);
      });
    }
    if (fails) failed.push_back(i);
  }
  return failed;
}

// Does object j, the last of objs, break a relation test with the objects before it
// (SamplingConfig::guard_relations)? Its own (a wall-standing object off the wall, a chair
// facing away from its table or, with `chairs` (SamplingConfig::guard_chairs), at none of
// the earlier tables, a nightstand beside no earlier bed, a TV stand no earlier seat
// faces), or one of the earlier objects' (relation_partners_failed).
bool breaks_relation(const std::vector<Object>& objs, size_t j, const FloorPlan& floor,
                     bool chairs) {
  const Object& o = objs[j];
  if (!floor.empty() && is_wall_standing(o.label) && !against_wall(o, floor)) return true;
  if (is_chair(o.label)) {
    const int t = table_of_chair(o, objs);
    if (t >= 0 && chair_table_angle(o, objs[static_cast<size_t>(t)]) > kChairAngle) return true;
  }
  // A chair with a table kept before it must stand at one.
  if (chairs && is_table_chair(o.label) &&
      any_before(objs, j, [](const Object& t) { return is_chair_table(t.label); }) &&
      !any_before(objs, j, [&](const Object& t) { return chair_at(o, t); }))
    return true;
  // A nightstand (TV stand) with a bed (seat) kept before it must stand by (be faced by) one.
  if (o.label == "nightstand" &&
      any_before(objs, j, [](const Object& b) { return is_bed(b.label); }) &&
      !any_before(objs, j,
                  [&](const Object& b) { return is_bed(b.label) && nightstand_beside(o, b); }))
    return true;
  if (o.label == "tv_stand" &&
      any_before(objs, j, [](const Object& s) { return is_seat(s.label); }) &&
      !any_before(objs, j,
                  [&](const Object& s) { return is_seat(s.label) && seat_faces_tv(s, o); }))
    return true;
  return !relation_partners_failed(objs, j).empty();
}

// Does object j (the last of objs) collide with an earlier object, leave the floor, sink
// below it, float above it or hang at a lamp's wrong height, (a wall-standing object) turn
// its back away from the nearest wall or break a relation with the objects before it? See
// SamplingConfig.
std::optional<GuardTest> failed_test(const std::vector<Object>& objs, size_t j,
                                     const FloorPlan& floor, const SamplingConfig& cfg) {
  const Object& o = objs[j];
  for (size_t i = 0; i < j; ++i) {
    if (collides(o, objs[i], cfg)) return GuardTest::kCollision;
  }
  double outside = 0;  // largest corner distance outside the floor, metres
  if (cfg.guard_rules) {
    if (!on_floor(o, floor, &outside)) return GuardTest::kFloor;
    if (!is_ceiling_object(o.label) && bottom_height(o) < -kBelowFloor) return GuardTest::kFloor;
  } else {
    outside = outside_distance(o, floor);
  }
  if (outside > cfg.outside_margin) return GuardTest::kFloor;
  if (cfg.guard_orientation && is_wall_standing(o.label) && !back_faces_nearest_wall(o, floor))
    return GuardTest::kOrientation;
  if (cfg.guard_heights) {
    if (!lamp_height_ok(o)) return GuardTest::kHeight;
    if (!is_ceiling_object(o.label) && !may_hang_on_wall(o.label) && bottom_height(o) > kFloating)
      return GuardTest::kHeight;
  }
  if (cfg.guard_relations && breaks_relation(objs, j, floor, cfg.guard_chairs.value_or(false)))
    return GuardTest::kRelation;
  return std::nullopt;
}

bool object_is_bad(const std::vector<Object>& objs, size_t j, const FloorPlan& floor,
                   const SamplingConfig& cfg) {
  return failed_test(objs, j, floor, cfg).has_value();
}

}  // namespace

const char* guard_test_name(GuardTest t) {
  switch (t) {
    case GuardTest::kCollision:
      return "collision";
    case GuardTest::kFloor:
      return "floor";
    case GuardTest::kOrientation:
      return "orientation";
    case GuardTest::kHeight:
      return "height";
    case GuardTest::kRelation:
      return "relation";
  }
  return "?";
}

SamplingConfig Sampler::resolved(SamplingConfig cfg) const {
  if (!cfg.guard_chairs) cfg.guard_chairs = model_.meta.guard_chairs;
  return cfg;
}

std::vector<Layout> Sampler::sample(const std::vector<SampleRequest>& requests,
                                    const SamplingConfig& given, SampleStats* stats) {
  given.validate();
  const SamplingConfig cfg = resolved(given);
  if (requests.empty()) return {};
  const auto t0 = std::chrono::steady_clock::now();
  c10::InferenceMode inference;  // no autograd, no version counters: cheaper ops at batch 1
  std::mt19937_64 count_rng(cfg.seed ^ 0x5eed5eedULL);
  std::vector<int> counts;
  for (size_t i = 0; i < requests.size(); ++i) {
    counts.push_back(resolve_count(requests[i], count_rng, "request " + std::to_string(i)));
  }
  SampleStats st;
  std::vector<Layout> out = sample_pass(requests, counts, cfg, cfg.seed, st);

  // SamplingConfig::key_piece_first draws the first object among the key pieces. The
  // models are trained on random orders, so a room with s key pieces has one of them first
  // with chance s / n (n given): drawn that way, it is s times as likely as the model makes
  // it (guarded living rooms had 29% more sofas than the ground truth, 32% fewer dining
  // tables). Keeping such a room with chance 1 / s, else drawing it again from another
  // seed, is rejection sampling of the model's rooms given that they have a key piece.
  if (cfg.key_piece_first && cfg.max_retries > 0) {
    auto key_pieces = [&](const Layout& l) {
      return std::count_if(l.objects.begin(), l.objects.end(), [&](const Object& o) {
        return is_key_piece(model_.meta.room_type, o.label);
      });
    };
    std::vector<size_t> open;  // requests drawn with a key piece first, not yet kept
    for (size_t i = 0; i < requests.size(); ++i) {
      const auto& objs = requests[i].condition.objects;
      if (std::all_of(objs.begin(), objs.end(), [](const ObjectCondition& o) { return o.empty(); }))
        open.push_back(i);
    }
    std::mt19937_64 keep_rng(cfg.seed ^ 0x6b657931ULL);
    std::uniform_real_distribution<double> u01(0.0, 1.0);
    for (int round = 1; round <= kKeyPieceRedraws && !open.empty(); ++round) {
      std::vector<size_t> redo;
      for (size_t i : open) {
        const auto s = key_pieces(out[i]);
        if (s > 1 && u01(keep_rng) * static_cast<double>(s) >= 1.0) redo.push_back(i);
      }
      if (redo.empty()) break;
      std::vector<SampleRequest> sub;
      std::vector<int> sub_counts;
      for (size_t i : redo) {
        sub.push_back(requests[i]);
        sub_counts.push_back(counts[i]);
      }
      std::vector<Layout> again =
          sample_pass(sub, sub_counts, cfg,
                      cfg.seed + 0x9e3779b97f4a7c15ULL * static_cast<uint64_t>(round), st);
      for (size_t q = 0; q < redo.size(); ++q) out[redo[q]] = std::move(again[q]);
      st.redrawn += static_cast<int64_t>(redo.size());
      open = std::move(redo);
    }
  }
  if (cfg.max_retries > 0 && cfg.guard_relations && cfg.guard_chairs.value_or(false) &&
      cfg.drop_unresolved)
    reseat_chairs(requests, out, cfg, st);
  st.layouts = static_cast<int64_t>(out.size());
  for (const Layout& l : out) st.objects += static_cast<int64_t>(l.objects.size());
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (stats != nullptr) *stats = st;
  return out;
}

void Sampler::reseat_chairs(const std::vector<SampleRequest>& requests, std::vector<Layout>& out,
                            const SamplingConfig& cfg, SampleStats& st) {
  auto has_class = [&](std::string_view label) {
    const auto& t = model_.meta.object_types;
    return !label.empty() && std::find(t.begin(), t.end(), label) != t.end();
  };
  std::vector<SampleRequest> again;          // one per layout with a chair to reseat
  std::vector<size_t> which;                 // its index in out
  std::vector<std::vector<Object>> settled;  // the objects it keeps as they are, in order
  for (size_t i = 0; i < out.size(); ++i) {
    const std::vector<Object>& objs = out[i].objects;
    // The condition's objects come first and are never moved (they are fixed).
    const size_t given = std::min(requests[i].condition.objects.size(), objs.size());
    std::vector<Object> keep, chairs;
    for (size_t q = 0; q < objs.size(); ++q) {
      const bool free_chair = q >= given && is_table_chair(objs[q].label) &&
                              std::none_of(objs.begin(), objs.end(),
                                           [&](const Object& t) { return chair_at(objs[q], t); });
      (free_chair ? chairs : keep).push_back(objs[q]);
    }
    if (chairs.empty()) continue;
    const bool table = std::any_of(keep.begin(), keep.end(),
                                   [](const Object& t) { return is_chair_table(t.label); });
    // A set without its table (the model drew none, or the guard resampled it away): the
    // first chair's slot becomes the table the set goes with, drawn before the others.
    const std::string_view new_table = table_for_chairs(chairs.front().label);
    const bool add_table = !table && chairs.size() >= 2 && has_class(new_table);
    if (!table && !add_table) {  // nothing to stand at: the chairs leave (never an empty room)
      if (keep.empty()) keep.push_back(chairs.front());
      st.dropped += static_cast<int64_t>(objs.size() - keep.size());
      out[i].objects = std::move(keep);
      continue;
    }
    SampleRequest r;
    r.floor = out[i].floor;
    r.n_objects = static_cast<int>(objs.size());
    for (const Object& o : keep) r.condition.objects.push_back(ObjectCondition::from_object(o));
    for (size_t c = 0; c < chairs.size(); ++c) {
      ObjectCondition oc;
      oc.label = add_table && c == 0 ? std::string(new_table) : chairs[c].label;
      r.condition.objects.push_back(oc);
    }
    again.push_back(std::move(r));
    which.push_back(i);
    settled.push_back(std::move(keep));
  }
  if (again.empty()) return;
  std::vector<int> counts;
  for (const SampleRequest& r : again) counts.push_back(r.n_objects);
  SampleStats pass;
  const std::vector<Layout> drawn =
      sample_pass(again, counts, cfg, cfg.seed ^ 0xc4a125eedULL, pass);
  // The pass's work adds to st; its layouts and objects are st's already, and what it left
  // unresolved or out is settled below, object by object.
  pass.layouts = pass.objects = pass.unresolved = pass.dropped = pass.redrawn = 0;
  pass.seconds = 0.0;
  st += pass;
  for (size_t q = 0; q < which.size(); ++q) {
    Layout& l = out[which[q]];
    std::vector<Object> objs = std::move(settled[q]);
    const size_t n_free = l.objects.size() - objs.size();  // a new table's slot was a chair's
    // Every object was fixed but the free ones' values, so the pass keeps them all, in
    // order: the free ones (a new table first, then the chairs) are its last. Each stays if
    // it passes the guard's tests against the objects kept before it, a chair only at a
    // table (the guard's relation test spares a chair in a room with none, since during
    // sampling its table may come later; here nothing comes later).
    const std::vector<Object>& d = drawn[q].objects;
    if (d.size() == l.objects.size()) {
      for (size_t c = d.size() - n_free; c < d.size(); ++c) {
        const bool chair = is_table_chair(d[c].label);
        objs.push_back(d[c]);
        const bool seated =
            !chair || std::any_of(objs.begin(), objs.end() - 1,
                                  [&](const Object& t) { return chair_at(objs.back(), t); });
        if (!seated || object_is_bad(objs, objs.size() - 1, l.floor, cfg)) {
          objs.pop_back();
        } else if (!chair) {
          ++st.tables_added;
        }
      }
    }
    if (objs.empty()) objs.push_back(l.objects.front());  // a room is never left empty
    st.dropped += static_cast<int64_t>(l.objects.size() - objs.size());
    l.objects = std::move(objs);
  }
}

std::vector<Layout> Sampler::sample_pass(const std::vector<SampleRequest>& requests,
                                         const std::vector<int>& counts, const SamplingConfig& cfg,
                                         uint64_t seed, SampleStats& st) {
  const ModelConfig& mc = model_.meta.config;
  Prepared p = prepare(requests, counts, tok_, mc, device_);
  const int64_t b = p.b, k = p.k, n_cls = mc.n_classes;
  const auto decoder_tokens = mc.decoder_tokens();  // decoder slot -> token
  auto gen = at::detail::createCPUGenerator(seed);

  ModelInput in;
  in.floor = p.floor;
  in.seq_cls = p.cls.clone();
  in.seq_val = p.val.clone();
  auto fixed = fixed_tensor(p, device_);  // (B, K, 8)
  in.cond_cls = torch::where(fixed.select(2, 0), p.cls, torch::full_like(p.cls, mc.mask_token()));
  in.cond_val = in.seq_val;  // shared storage: C and S agree
  in.cond_masked = fixed.narrow(2, 1, kNumAttrs).logical_not();
  in.n_objects =
      torch::tensor(std::vector<int64_t>(counts.begin(), counts.end()), torch::kLong).to(device_);

  // g_psi depends on the floor alone: once per layout, not at every encoder refresh.
  const torch::Tensor boundary = model_.model->boundary_feature(p.floor);  // (B, D)
  // The occupancy input's floor and C-fixed footprints: fixed tokens never change.
  const torch::Tensor scene = model_.model->occupancy_scene(in);  // (B, 2, m, m) or undefined

  // The cache (cfg.use_cache): the decoder is fed only what it has not seen (see
  // CofsModelImpl::decode_step), and works on the live rows only: layouts with a free
  // token in the current object or a later one (an object boundary is where a layout can
  // finish; retries stay inside an object). The encoder runs on the live rows, cut to
  // their longest k (the rest is padding for all of them). Rows that are not live get a
  // zero decoder state: they are inactive, and the heads still run on all B rows, so that
  // the generator draws exactly what the uncached path draws.
  const bool use_cache = cfg.use_cache;
  DecoderCache cache;
  std::vector<int64_t> last_free_object(static_cast<size_t>(b), -1);  // per layout, -1 = none
  for (int64_t bi = 0; bi < b; ++bi) {
    for (int64_t j = 0; j < k; ++j) {
      for (int64_t r = 0; r < kT; ++r) {
        if (!p.is_fixed(bi, j, r)) last_free_object[static_cast<size_t>(bi)] = j;
      }
    }
  }
  std::vector<int64_t> live;  // rows of the batch in the cache, ascending
  for (int64_t bi = 0; bi < b; ++bi) live.push_back(bi);
  torch::Tensor live_t = torch::tensor(live, torch::kLong).to(device_);  // (B') long
  int64_t live_k = k;  // longest k among the live rows
  auto update_live = [&](int64_t j) {
    std::vector<int64_t> keep, keep_pos;
    for (size_t i = 0; i < live.size(); ++i) {
      if (last_free_object[static_cast<size_t>(live[i])] >= j) {
        keep.push_back(live[i]);
        keep_pos.push_back(static_cast<int64_t>(i));
      }
    }
    if (keep.size() == live.size()) return;
    if (!cache.memory_kv.empty())
      cache.keep_rows(torch::tensor(keep_pos, torch::kLong).to(device_));
    live = std::move(keep);
    live_t = torch::tensor(live, torch::kLong).to(device_);
    live_k = 1;
    for (int64_t bi : live) live_k = std::max<int64_t>(live_k, counts[static_cast<size_t>(bi)]);
  };
  auto live_rows = [&](const torch::Tensor& x) {  // (B, ...) -> (B', ...)
    return static_cast<int64_t>(live.size()) == b ? x : x.index_select(0, live_t);
  };

  torch::Tensor memory, memory_mask;
  bool dirty = true, encoded = false;
  // `retry`: a retry of the guard (SamplingConfig::exact_retries).
  auto encode_if_needed = [&](bool object_start, bool retry) {
    const Refresh mode = retry && !cfg.exact_retries && cfg.refresh == Refresh::kToken
                             ? Refresh::kObject
                             : cfg.refresh;
    const bool need =
        !encoded ||
        (dirty && (mode == Refresh::kToken || (mode == Refresh::kObject && object_start)));
    if (!need) return;
    if (use_cache) {
      ModelInput sub;
      sub.cond_cls = live_rows(in.cond_cls).narrow(1, 0, live_k);             // (B', K')
      sub.cond_val = live_rows(in.cond_val).narrow(1, 0, live_k);             // (B', K', 7)
      sub.cond_masked = live_rows(in.cond_masked).narrow(1, 0, live_k);       // (B', K', 7)
      sub.n_objects = live_rows(in.n_objects);                                // (B')
      auto [mem, mem_mask] = model_.model->encode(sub, live_rows(boundary));  // (B', 8K' + 1, D)
      model_.model->set_memory(cache, mem, mem_mask);
      if (scene.defined() && !cache.scene.defined())
        cache.scene = live_rows(scene);  // (B', 2, m, m)
    } else {
      std::tie(memory, memory_mask) = model_.model->encode(in, boundary);
    }
    encoded = true;
    dirty = false;
    ++st.encoder_runs;
  };
  // Decoder state (B, D) at position t.
  auto decode_at = [&](int64_t t) {
    if (!use_cache)
      return model_.model->decode(memory, memory_mask, in.seq_cls, in.seq_val, t + 1, scene)
          .select(1, t);
    auto h_live = model_.model->decode_step(cache, live_rows(in.seq_cls), live_rows(in.seq_val),
                                            t);  // (B', D)
    if (static_cast<int64_t>(live.size()) == b) return h_live;
    return torch::zeros({b, h_live.size(1)}, h_live.options()).index_copy_(0, live_t, h_live);
  };

  std::vector<uint8_t> redo(static_cast<size_t>(b));
  std::vector<GuardTest> why(static_cast<size_t>(b), GuardTest::kCollision);  // a redo's test
  // Objects left out of the layout (drop_unresolved), (B, K) host.
  std::vector<uint8_t> dropped(static_cast<size_t>(b * k), 0);
  std::vector<uint8_t> keep_key(static_cast<size_t>(b));  // object j is the room's lone key piece
  const int keep_class_attempts = cfg.max_retries / 2;
  // SamplingConfig::snap_yaw_deg: a drawn yaw this close to the walls' directions is put on them.
  const bool snap_yaw = cfg.max_retries > 0 && cfg.snap_yaw_deg > 0.0;
  const double snap_rad = deg_to_rad(cfg.snap_yaw_deg);
  std::vector<uint8_t> snap_class(static_cast<size_t>(n_cls), 0);  // (C): not an angled seat
  for (int64_t c = 0; c < n_cls && snap_yaw; ++c)
    snap_class[static_cast<size_t>(c)] =
        !is_angled_seat(model_.meta.object_types[static_cast<size_t>(c)]);
  // SamplingConfig::key_piece_first: the room type's key-piece classes (C) and the layouts
  // (no fixed token) whose first object is drawn among them.
  torch::Tensor not_key;  // (C) bool: true for the classes that are not key pieces
  std::vector<uint8_t> key_first(static_cast<size_t>(b), 0);
  if (cfg.key_piece_first && cfg.max_retries > 0) {
    std::vector<uint8_t> nk(static_cast<size_t>(n_cls));
    bool any_key = false;
    for (int64_t c = 0; c < n_cls; ++c) {
      const bool key =
          is_key_piece(model_.meta.room_type, model_.meta.object_types[static_cast<size_t>(c)]);
      nk[static_cast<size_t>(c)] = !key;
      any_key |= key;
    }
    if (any_key) {
      not_key =
          torch::tensor(std::vector<int64_t>(nk.begin(), nk.end()), torch::kLong).to(torch::kBool);
      for (int64_t bi = 0; bi < b; ++bi) {
        bool any_fixed = false;
        // (the slots past a layout's own object count are padding, marked fixed)
        for (int64_t i = 0; i < p.counts[static_cast<size_t>(bi)] && !any_fixed; ++i) {
          for (int64_t r = 0; r < kT && !any_fixed; ++r) any_fixed = p.is_fixed(bi, i, r);
        }
        key_first[static_cast<size_t>(bi)] = !any_fixed;
      }
    }
  }
  for (int64_t j = 0; j < k; ++j) {
    std::fill(keep_key.begin(), keep_key.end(), 0);
    for (int64_t bi = 0; bi < b; ++bi) {
      bool any_free = false;
      for (int64_t r = 0; r < kT; ++r) any_free |= !p.is_fixed(bi, j, r);
      redo[static_cast<size_t>(bi)] = any_free;
    }
    for (int attempt = 0;; ++attempt) {
      bool object_start = true;
      // r: the decoder slot (position j * kT + r); tr: the token it carries (0 = class,
      // 1 + a = attribute a), by mc.attribute_order.
      for (int64_t r = 0; r < kT; ++r) {
        const int64_t tr = decoder_tokens[static_cast<size_t>(r)];
        std::vector<uint8_t> act(static_cast<size_t>(b));
        bool any = false;
        for (int64_t bi = 0; bi < b; ++bi) {
          // The guard's first max_retries / 2 retries keep the sampled class and redraw
          // only where the object goes (resampling the class as well skews the class
          // histogram towards what fits anywhere); the later ones redraw the class too.
          // (Keeping it through all the retries, session 20, left out 2.5-3% of the
          // objects and did not bring the class histograms closer on 200 test rooms of
          // three room types: docs/quality.md.)
          const bool keep_class =
              tr == 0 && attempt > 0 &&
              (attempt <= keep_class_attempts || keep_key[static_cast<size_t>(bi)] != 0);
          act[static_cast<size_t>(bi)] =
              redo[static_cast<size_t>(bi)] && !p.is_fixed(bi, j, tr) && !keep_class;
          any |= act[static_cast<size_t>(bi)] != 0;
        }
        if (!any) continue;
        cfg.deadline.check("sampling");  // between steps: the server's request timeout
        if (use_cache) update_live(j);
        encode_if_needed(object_start, attempt > 0);
        object_start = false;
        const int64_t t = j * kT + r;
        auto h = decode_at(t);  // (B, D)
        ++st.decoder_runs;
        auto act_t = torch::from_blob(act.data(), {b}, torch::kUInt8).to(torch::kBool).to(device_);
        if (tr == 0) {
          auto all_logits = use_cache ? model_.model->class_logits_step(h)
                                      : model_.model->class_logits(h);  // (B, C + 1)
          auto logits = all_logits.narrow(-1, 0, n_cls).to(torch::kCPU).to(torch::kFloat);
          if (j == 0 && not_key.defined()) {
            for (int64_t bi = 0; bi < b; ++bi) {
              if (key_first[static_cast<size_t>(bi)] != 0)
                logits[bi].masked_fill_(not_key, -std::numeric_limits<float>::infinity());
            }
          }
          auto probs = torch::softmax(logits / cfg.temperature, -1);                  // (B, C)
          auto c = torch::multinomial(probs, 1, false, gen).squeeze(-1).to(device_);  // (B)
          auto col = in.seq_cls.select(1, j);
          col.copy_(torch::where(act_t, c, col));
          auto ccol = in.cond_cls.select(1, j);
          ccol.copy_(torch::where(act_t, c, ccol));
        } else {
          const int attr = static_cast<int>(tr - 1);
          // The translation grid's tx and tz read the object's cell features (and tz its tx).
          torch::Tensor cells, tx;
          if (mc.translation_grid > 0 && (attr == kTx || attr == kTz)) {
            if (use_cache) {
              auto live_cells = model_.model->grid_cells_step(cache, live_rows(in.seq_val), j,
                                                              live_rows(in.seq_cls));
              cells = static_cast<int64_t>(live.size()) == b
                          ? live_cells
                          : torch::zeros(
                                {b, live_cells.size(1), live_cells.size(2), live_cells.size(3)},
                                live_cells.options())
                                .index_copy_(0, live_t, live_cells);  // (B, C_L, G, G)
            } else {
              cells = model_.model->occupancy_pass(in.seq_val, scene, j, j, true, in.seq_cls)
                          .cells.select(1, 0);
            }
            tx = in.seq_val.select(1, j).select(1, kTx);  // (B)
          }
          // cfg.angle_fit: the yaw reads the floor and the object's drawn position and sizes.
          torch::Tensor floor, val, cls;
          if (mc.angle_fit && attr == kYaw) {
            // (B, 1, m, m), or with angle_fit_overlap (B, 2, m, m): and the floor objects so far
            floor = angle_fit_floor(scene.narrow(1, 0, 1), in.seq_cls, in.seq_val, j, j, mc);
            val = in.seq_val.select(1, j);  // (B, 7)
            cls = in.seq_cls.select(1, j);  // (B): the class, drawn before the yaw
          }
          auto params =
              (use_cache ? model_.model->mixture_params_step(h, attr, cells, tx, floor, val, cls)
                         : model_.model->mixture_params(h, attr, cells, tx, floor, val, cls))
                  .to(torch::kCPU)
                  .to(torch::kFloat);                                          // (B, 3M)
          auto v = mixture_sample(params, cfg.temperature, gen).contiguous();  // (B) host
          if (attr == kYaw && snap_yaw) {
            auto va = v.accessor<float, 1>();
            const auto cls_j = in.seq_cls.select(1, j).to(torch::kCPU).contiguous();  // (B)
            const auto ca = cls_j.accessor<int64_t, 1>();  // the class, drawn before the yaw
            for (int64_t bi = 0; bi < b; ++bi) {
              if (act[static_cast<size_t>(bi)] == 0) continue;
              const int64_t c = ca[bi];
              if (c < 0 || c >= n_cls || snap_class[static_cast<size_t>(c)] == 0) continue;
              const double yaw = tok_.bounds.denormalize(kYaw, va[bi]);
              const double off = yaw_off_walls(yaw, requests[static_cast<size_t>(bi)].floor);
              // (float rounding leaves an on-wall yaw up to ~3e-7 off: not a snap)
              if (std::abs(off) <= 1e-6 || std::abs(off) > snap_rad) continue;
              va[bi] = tok_.bounds.normalize(kYaw, wrap_angle(static_cast<float>(yaw - off)));
              ++st.snapped;
            }
          }
          v = v.to(device_);
          auto col = in.seq_val.select(1, j).select(1, attr);
          col.copy_(torch::where(act_t, v, col));
          auto mcol = in.cond_masked.select(1, j).select(1, attr);
          mcol.copy_(torch::where(act_t, torch::zeros_like(mcol), mcol));
        }
        dirty = true;
      }
      if (cfg.max_retries == 0) break;
      // Check the objects just sampled; resample the ones that collide or leave the floor.
      auto cls_cpu = in.seq_cls.to(torch::kCPU);
      auto val_cpu = in.seq_val.to(torch::kCPU).contiguous();
      // The room's key piece (a bed in a bedroom, a sofa, the dining table) keeps its
      // class through every retry while no earlier object is one: redrawing it traded
      // beds that did not fit for nightstands (bedrooms without a bed 3% raw, 9% guarded).
      auto lone_key_piece = [&](int64_t bi) {
        auto key = [&](int64_t i) {
          const int64_t c = cls_cpu[bi][i].item<int64_t>();
          return c >= 0 && c < n_cls &&
                 is_key_piece(model_.meta.room_type,
                              model_.meta.object_types[static_cast<size_t>(c)]);
        };
        if (!key(j)) return false;
        for (int64_t i = 0; i < j; ++i) {
          if (key(i)) return false;
        }
        return true;
      };
      bool any_bad = false;
      for (int64_t bi = 0; bi < b; ++bi) {
        if (!redo[static_cast<size_t>(bi)]) continue;
        const FloorPlan& floor = requests[static_cast<size_t>(bi)].floor;
        std::vector<Object> objs;    // the objects kept so far, then object j
        std::vector<int64_t> index;  // their positions in the sequence
        auto gather = [&] {
          objs.clear();
          index.clear();
          for (int64_t i = 0; i <= j; ++i) {
            if (i < j && dropped[static_cast<size_t>(bi * k + i)] != 0) continue;
            objs.push_back(
                tok_.decode_object(cls_cpu[bi][i].item<int64_t>(),
                                   val_cpu.data_ptr<float>() + (bi * k + i) * kNumAttrs));
            index.push_back(i);
          }
        };
        auto has_fixed = [&](int64_t i) {
          bool any = false;
          for (int64_t r = 0; r < kT; ++r) any |= p.is_fixed(bi, i, r);
          return any;
        };
        gather();
        const std::optional<GuardTest> failed = failed_test(objs, objs.size() - 1, floor, cfg);
        bool bad = failed.has_value();
        if (bad) why[static_cast<size_t>(bi)] = *failed;
        if (bad && attempt >= cfg.max_retries) {
          const bool key = lone_key_piece(bi);
          // A room is never left empty: an object with none kept before it stays.
          if (cfg.drop_unresolved && !key && !has_fixed(j) && objs.size() > 1) {
            dropped[static_cast<size_t>(bi * k + j)] = 1;
            ++st.dropped;
          } else {
            if (cfg.drop_unresolved && key) {
              // The room's bed (sofa, table) stays: the free objects drawn before it that
              // it collides with make room (a nightstand where the bed must go), and so do
              // those whose relation it fails (a nightstand it does not stand beside).
              const Object& piece = objs.back();
              std::vector<uint8_t> leave(objs.size(), 0);
              for (size_t q = 0; q + 1 < objs.size(); ++q) leave[q] = collides(piece, objs[q], cfg);
              if (cfg.guard_relations) {
                for (size_t q : relation_partners_failed(objs, objs.size() - 1)) leave[q] = 1;
              }
              for (size_t q = 0; q + 1 < objs.size(); ++q) {
                if (leave[q] == 0 || has_fixed(index[q])) continue;
                dropped[static_cast<size_t>(bi * k + index[q])] = 1;
                ++st.dropped;
              }
              gather();
              bad = object_is_bad(objs, objs.size() - 1, floor, cfg);
            }
            if (bad) ++st.unresolved;
          }
        }
        redo[static_cast<size_t>(bi)] = bad;
        any_bad |= bad;
      }
      if (!any_bad || attempt >= cfg.max_retries) break;
      // Reset the free tokens of the bad objects to MASK in C.
      for (int64_t bi = 0; bi < b; ++bi) {
        if (!redo[static_cast<size_t>(bi)]) continue;
        ++st.retries;
        ++st.retries_by_test[static_cast<size_t>(why[static_cast<size_t>(bi)])];
        // Only a key piece the model drew first is kept: one that a later retry drew in
        // place of another class (a nightstand that did not fit) may be redrawn again;
        // locking it left beds that fit nowhere (1-object rooms of 1.5 x 2 m: 27 of 64
        // unresolved, now 10; ShippedBehaviour.GuardKeepsTheBeds...).
        if (attempt == 0) keep_key[static_cast<size_t>(bi)] = lone_key_piece(bi);
        if (!p.is_fixed(bi, j, 0) && attempt + 1 > keep_class_attempts &&
            keep_key[static_cast<size_t>(bi)] == 0) {
          in.cond_cls.index_put_({bi, j}, mc.mask_token());
          if (attempt == keep_class_attempts) {  // the object's first redraw
            ++st.classes_redrawn;
            const int64_t c = cls_cpu[bi][j].item<int64_t>();
            if (c >= 0 && c < n_cls)
              ++st.classes_redrawn_by_label[model_.meta.object_types[static_cast<size_t>(c)]];
          }
        }
        for (int64_t r = 1; r < kT; ++r) {
          if (!p.is_fixed(bi, j, r)) in.cond_masked.index_put_({bi, j, r - 1}, true);
        }
      }
      dirty = true;
      // Positions after object j's first one read its tokens, which are resampled.
      if (use_cache) cache.truncate(j * kT + 1);
    }
  }

  auto cls_cpu = in.seq_cls.to(torch::kCPU);
  auto val_cpu = in.seq_val.to(torch::kCPU).contiguous();
  std::vector<Layout> out;
  out.reserve(static_cast<size_t>(b));
  for (int64_t bi = 0; bi < b; ++bi) {
    const SampleRequest& r = requests[static_cast<size_t>(bi)];
    Layout l;
    l.room_type = model_.meta.room_type;
    l.floor = r.floor;
    for (int64_t j = 0; j < counts[static_cast<size_t>(bi)]; ++j) {
      if (dropped[static_cast<size_t>(bi * k + j)] != 0) continue;
      Object o = tok_.decode_object(cls_cpu[bi][j].item<int64_t>(),
                                    val_cpu.data_ptr<float>() + (bi * k + j) * kNumAttrs);
      if (j < static_cast<int64_t>(r.condition.objects.size())) {
        // Fixed values exactly as given (not through the [-1, 1] round trip).
        const ObjectCondition& oc = r.condition.objects[static_cast<size_t>(j)];
        AttrValues v = attr_values(o);
        for (size_t a = 0; a < kNumAttrs; ++a) {
          if (oc.values[a]) v[a] = *oc.values[a];
        }
        set_attr_values(o, v);
        if (oc.label) o.label = *oc.label;
      }
      l.objects.push_back(std::move(o));
    }
    out.push_back(std::move(l));
  }
  return out;
}

namespace {

// Log-likelihood of every token of `layout` for each of B copies of C, where copy i masks
// the tokens marked in masks[i] (K x 8 bools). Returns (B, K, 8) log-likelihoods.
torch::Tensor masked_token_logp(CofsModel& model, const Tokenizer& tok, const Layout& layout,
                                const std::vector<std::vector<uint8_t>>& masks,
                                const torch::Device& device) {
  const ModelConfig& mc = model->config();
  const int64_t k = static_cast<int64_t>(layout.objects.size());
  const int64_t b = static_cast<int64_t>(masks.size());
  if (k == 0) throw InputError("the layout has no objects");
  if (layout.floor.empty()) throw InputError("the layout has no floor plan");
  if (k > mc.max_objects) {
    throw InputError("the layout has " + std::to_string(k) +
                     " objects, the model handles at most " + std::to_string(mc.max_objects));
  }
  const RoomTokens rt = tok.encode(layout, 0.0, {});
  auto cls = torch::tensor(rt.cls, torch::kLong).view({1, k});
  auto val = torch::tensor(rt.val).view({1, k, kNumAttrs});
  std::vector<uint8_t> flat;
  for (const auto& m : masks) flat.insert(flat.end(), m.begin(), m.end());
  auto mask = torch::from_blob(flat.data(), {b, k, kT}, torch::kUInt8).to(torch::kBool);
  ModelInput in;
  in.floor = torch::tensor(rt.floor)
                 .view({1, 1, mc.mask_size, mc.mask_size})
                 .expand({b, 1, mc.mask_size, mc.mask_size})
                 .to(device);
  in.seq_cls = cls.expand({b, k}).to(device);
  in.seq_val = val.expand({b, k, kNumAttrs}).to(device);
  in.cond_cls = torch::where(mask.select(2, 0), torch::full({b, k}, mc.mask_token(), torch::kLong),
                             cls.expand({b, k}))
                    .to(device);
  in.cond_val = in.seq_val;
  in.cond_masked = mask.narrow(2, 1, kNumAttrs).to(device);
  in.n_objects = torch::full({b}, k, torch::kLong).to(device);
  ModelOutput out = model->forward(in);
  auto cls_logp = torch::log_softmax(out.cls_logits.narrow(1, 0, k).narrow(2, 0, mc.n_classes), -1)
                      .gather(-1, in.seq_cls.unsqueeze(-1));                       // (B, K, 1)
  auto val_logp = -mixture_nll(out.mix_params, in.seq_val);                        // (B, K, 7)
  return torch::cat({cls_logp, val_logp}, -1).to(torch::kCPU).to(torch::kDouble);  // (B, K, 8)
}

// A layout scored by a model of another room type would be scored with the wrong classes.
void check_room_type(const Layout& layout, const ModelMeta& meta) {
  if (!layout.room_type.empty() && room_type(layout.room_type).name != meta.room_type) {
    throw InputError("the layout is a " + layout.room_type + ", the model is for " +
                     meta.room_type);
  }
}

}  // namespace

std::vector<ObjectScore> Sampler::object_scores(const Layout& layout) {
  std::vector<int> all(layout.objects.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  return object_scores(layout, all);
}

std::vector<ObjectScore> Sampler::object_scores(const Layout& layout,
                                                const std::vector<int>& objects) {
  c10::InferenceMode inference;  // no autograd, no version counters: cheaper ops at batch 1
  check_room_type(layout, model_.meta);
  const int64_t k = static_cast<int64_t>(layout.objects.size());
  if (objects.empty()) return {};
  std::vector<std::vector<uint8_t>> masks;
  for (int j : objects) {
    if (j < 0 || j >= k) {
      throw InputError("object index " + std::to_string(j) + " is outside the layout's " +
                       std::to_string(k) + " objects");
    }
    for (int64_t r = 0; r < kT; ++r) {
      std::vector<uint8_t> m(static_cast<size_t>(k * kT), 0);
      m[static_cast<size_t>(j * kT + r)] = 1;
      masks.push_back(std::move(m));
    }
  }
  auto logp =
      masked_token_logp(model_.model, tok_, layout, masks, device_).contiguous();  // (8n, K, 8)
  const double* lp = logp.data_ptr<double>();
  std::vector<ObjectScore> scores(objects.size());
  for (size_t n = 0; n < objects.size(); ++n) {
    const int64_t j = objects[n];
    ObjectScore& s = scores[n];
    s.index = static_cast<int>(j);
    s.log_likelihood = 0;
    for (int64_t r = 0; r < kT; ++r) {
      const double v = lp[((static_cast<int64_t>(n) * kT + r) * k + j) * kT + r];
      s.token_log_likelihood[static_cast<size_t>(r)] = v;
      s.log_likelihood += v;
    }
  }
  return scores;
}

std::pair<double, int64_t> Sampler::layout_nll(const Layout& layout) {
  c10::InferenceMode inference;  // no autograd, no version counters: cheaper ops at batch 1
  check_room_type(layout, model_.meta);
  const int64_t k = static_cast<int64_t>(layout.objects.size());
  // Decoder position t = 8 j + r carries object j's token tokens[r]; token c of object j
  // sits at decoder position 8 j + slots[c] (the identity in the paper's attribute order).
  const auto tokens = model_.meta.config.decoder_tokens();
  const auto slots = model_.meta.config.decoder_slots();
  std::vector<std::vector<uint8_t>> masks;  // per decoder position t, (K x 8) in token order
  for (int64_t t = 0; t < k * kT; ++t) {
    std::vector<uint8_t> m(static_cast<size_t>(k * kT), 0);
    for (int64_t u = 0; u < k * kT; ++u) {  // C holds the tokens before t
      m[static_cast<size_t>(u)] = (u / kT) * kT + slots[static_cast<size_t>(u % kT)] >= t;
    }
    masks.push_back(std::move(m));
  }
  auto logp = masked_token_logp(model_.model, tok_, layout, masks, device_);
  double nll = 0;
  for (int64_t t = 0; t < k * kT; ++t)
    nll -= logp[t][t / kT][tokens[static_cast<size_t>(t % kT)]].item<double>();
  return {nll, k * kT};
}

std::vector<std::vector<ClassProbability>> Sampler::class_probabilities(
    const std::vector<SampleRequest>& requests) {
  c10::InferenceMode inference;  // no autograd, no version counters: cheaper ops at batch 1
  if (requests.empty()) return {};
  std::mt19937_64 rng(1);
  std::vector<int> counts;
  for (size_t i = 0; i < requests.size(); ++i) {
    const SampleRequest& r = requests[i];
    const std::string where = "query " + std::to_string(i);
    if (r.condition.objects.empty()) throw InputError(where + ": no object to query");
    for (size_t j = 0; j + 1 < r.condition.objects.size(); ++j) {
      if (!r.condition.objects[j].complete()) {
        throw InputError(where + ": objects[" + std::to_string(j) +
                         "] must be complete (only the last object is queried)");
      }
    }
    SampleRequest exact = r;
    exact.n_objects = static_cast<int>(r.condition.objects.size());
    counts.push_back(resolve_count(exact, rng, where));
  }
  const ModelConfig& mc = model_.meta.config;
  Prepared p = prepare(requests, counts, tok_, mc, device_);
  auto fixed = fixed_tensor(p, device_);
  ModelInput in;
  in.floor = p.floor;
  in.seq_cls = p.cls;
  in.seq_val = p.val;
  in.cond_cls = torch::where(fixed.select(2, 0), p.cls, torch::full_like(p.cls, mc.mask_token()));
  in.cond_val = p.val;
  in.cond_masked = fixed.narrow(2, 1, kNumAttrs).logical_not();
  in.n_objects =
      torch::tensor(std::vector<int64_t>(counts.begin(), counts.end()), torch::kLong).to(device_);
  auto [memory, memory_mask] = model_.model->encode(in);
  int64_t longest = 0;
  for (int c : counts) longest = std::max<int64_t>(longest, (c - 1) * kT + 1);
  auto h = model_.model->decode(memory, memory_mask, in.seq_cls, in.seq_val, longest,
                                model_.model->occupancy_scene(in));  // (B, L, D)
  std::vector<int64_t> pos;
  for (int c : counts) pos.push_back((c - 1) * kT);
  auto idx =
      torch::tensor(pos, torch::kLong).to(device_).view({p.b, 1, 1}).expand({p.b, 1, h.size(2)});
  auto hq = h.gather(1, idx).squeeze(1);  // (B, D)
  auto probs = torch::softmax(model_.model->class_logits(hq).narrow(-1, 0, mc.n_classes), -1)
                   .to(torch::kCPU)
                   .to(torch::kDouble);
  std::vector<std::vector<ClassProbability>> out(static_cast<size_t>(p.b));
  for (int64_t bi = 0; bi < p.b; ++bi) {
    for (int64_t c = 0; c < mc.n_classes; ++c) {
      out[static_cast<size_t>(bi)].push_back(
          {tok_.object_types[static_cast<size_t>(c)], probs[bi][c].item<double>()});
    }
    std::sort(out[static_cast<size_t>(bi)].begin(), out[static_cast<size_t>(bi)].end(),
              [](const auto& a, const auto& c) { return a.probability > c.probability; });
  }
  return out;
}

}  // namespace cofs
