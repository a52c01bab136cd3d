#include "eval/behaviour.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "core/error.h"
#include "eval/metrics.h"
#include "layout/geometry.h"
#include "layout/plausibility.h"
#include "layout/room_type.h"
#include "model/mixture.h"
#include "model/tokenizer.h"
#include "sample/chunked.h"
#include "train/batch.h"

namespace cofs {

double CopyStats::class_rate() const {
  return objects > 0 ? static_cast<double>(class_correct) / static_cast<double>(objects) : 0.0;
}

double CopyStats::value_rate(int attr) const {
  return objects > 0
             ? static_cast<double>(within[static_cast<size_t>(attr)]) / static_cast<double>(objects)
             : 0.0;
}

double CopyStats::min_value_rate() const {
  double m = 1.0;
  for (int a = 0; a < kNumAttrs; ++a) m = std::min(m, value_rate(a));
  return m;
}

CopyStats copy_test(LoadedModel& lm, const std::vector<Layout>& rooms, double tolerance_bins,
                    const torch::Device& device) {
  torch::NoGradGuard ng;
  lm.model->eval();
  const Tokenizer tok = lm.meta.tokenizer();
  const double tol = tolerance_bins * kMixtureBinWidth;
  CopyStats s;
  std::mt19937_64 rng(1);
  for (size_t start = 0; start < rooms.size(); start += 32) {
    std::vector<RoomTokens> tokens;
    for (size_t i = start; i < std::min(rooms.size(), start + 32); ++i) {
      if (rooms[i].objects.empty()) continue;
      tokens.push_back(tok.encode(rooms[i], 0.0, {}));
    }
    if (tokens.empty()) continue;
    std::vector<const RoomTokens*> ptrs;
    for (const auto& t : tokens) ptrs.push_back(&t);
    ModelInput in = make_batch(ptrs, lm.meta.config, {0.0, 0.0}, rng, device);  // nothing masked
    ModelOutput out = lm.model->forward(in);
    const int64_t k = in.seq_cls.size(1);
    auto pred_cls = out.cls_logits.narrow(1, 0, k).argmax(-1).cpu();  // (B, K)
    auto mode = mixture_mode(out.mix_params).cpu();                   // (B, K, 7)
    auto truth_cls = in.seq_cls.cpu();
    auto truth_val = in.seq_val.cpu();
    auto n = in.n_objects.cpu();
    for (int64_t b = 0; b < in.seq_cls.size(0); ++b) {
      for (int64_t j = 0; j < n[b].item<int64_t>(); ++j) {
        s.objects += 1;
        if (pred_cls[b][j].item<int64_t>() == truth_cls[b][j].item<int64_t>()) s.class_correct += 1;
        for (int a = 0; a < kNumAttrs; ++a) {
          const double err =
              std::abs(mode[b][j][a].item<double>() - truth_val[b][j][a].item<double>());
          if (err <= tol) s.within[static_cast<size_t>(a)] += 1;
        }
      }
    }
  }
  return s;
}

std::vector<double> value_distribution(LoadedModel& lm, const Layout& room, int object, int attr,
                                       const torch::Device& device) {
  if (object < 0 || object >= static_cast<int>(room.objects.size())) {
    throw InputError("value_distribution: object " + std::to_string(object) +
                     " outside the room's " + std::to_string(room.objects.size()) + " objects");
  }
  if (attr < 0 || attr >= kNumAttrs)
    throw InputError("value_distribution: attribute " + std::to_string(attr));
  torch::NoGradGuard ng;
  lm.model->eval();
  const Tokenizer tok = lm.meta.tokenizer();
  std::vector<int> order(room.objects.size());
  std::iota(order.begin(), order.end(), 0);
  std::swap(order[0], order[static_cast<size_t>(object)]);
  const RoomTokens t = tok.encode(room, 0.0, order);
  std::mt19937_64 rng(1);
  ModelInput in = make_batch({&t}, lm.meta.config, {1.0, 1.0}, rng, device);  // C all MASK
  ModelOutput out = lm.model->forward(in);
  auto p = mixture_bin_probs(out.mix_params.select(1, 0).select(1, attr)).cpu();  // (1, 256)
  std::vector<double> v(static_cast<size_t>(p.size(-1)));
  for (size_t i = 0; i < v.size(); ++i) v[i] = p[0][static_cast<int64_t>(i)].item<double>();
  return v;
}

std::vector<double> yaw_distribution(LoadedModel& lm, const Layout& room, int object,
                                     const torch::Device& device) {
  return value_distribution(lm, room, object, kYaw, device);
}

double yaw_dependence(LoadedModel& lm, const std::vector<Layout>& rooms,
                      const torch::Device& device, int64_t* n) {
  double sum = 0;
  int64_t count = 0;
  for (const auto& room : rooms) {
    for (size_t i = 0; i < room.objects.size(); ++i) {
      if (!is_wall_standing(room.objects[i].label)) continue;
      Layout moved = room;
      Object& o = moved.objects[i];
      o.position.x = -o.position.x;
      o.position.z = -o.position.z;
      o.yaw = wrap_angle(static_cast<float>(o.yaw + M_PI));
      if (!lm.meta.bounds.contains(kTx, o.position.x) ||
          !lm.meta.bounds.contains(kTz, o.position.z))
        break;
      sum += total_variation(yaw_distribution(lm, room, static_cast<int>(i), device),
                             yaw_distribution(lm, moved, static_cast<int>(i), device));
      ++count;
      break;
    }
  }
  if (n) *n = count;
  return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

double floor_dependence(LoadedModel& lm, const std::vector<Layout>& rooms,
                        const torch::Device& device, int64_t* n) {
  double sum = 0;
  int64_t count = 0;
  for (size_t i = 0; rooms.size() >= 2 && i < rooms.size(); ++i) {
    const Layout& room = rooms[i];
    const Layout& other = rooms[(i + 1) % rooms.size()];
    if (room.objects.empty() || is_ceiling_object(room.objects[0].label)) continue;
    Layout swapped = room;
    swapped.floor = other.floor;
    double tv = 0;
    for (int attr : {kTx, kTz}) {
      tv += total_variation(value_distribution(lm, room, 0, attr, device),
                            value_distribution(lm, swapped, 0, attr, device));
    }
    sum += tv / 2;
    ++count;
  }
  if (n) *n = count;
  return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

namespace {

// Whether every value of `c` lies in the model's value range (the sampler refuses one
// outside it as a condition).
bool fits_bounds(const AttrBounds& bounds, const ObjectCondition& c) {
  for (int a = 0; a < kNumAttrs; ++a) {
    const auto& v = c.values[static_cast<size_t>(a)];
    if (v && !bounds.contains(a, *v)) return false;
  }
  return true;
}

}  // namespace

double KeyPieceStats::rate() const {
  return share(overlapping, rooms);
}

double KeyPieceStats::mirror_rate() const {
  return share(overlapping_mirror, mirror_rooms);
}

KeyPieceStats key_piece_respect(LoadedModel& lm, const std::vector<Layout>& rooms,
                                const SamplingConfig& cfg, const torch::Device& device) {
  struct Case {
    Object piece, mirror;
    bool mirror_on_floor;
  };
  std::vector<Case> cases;
  std::vector<SampleRequest> requests;
  for (size_t r = 0; r < rooms.size(); ++r) {
    const Layout& room = rooms[r];
    const auto key = std::find_if(room.objects.begin(), room.objects.end(), [&](const Object& o) {
      return is_key_piece(lm.meta.room_type, o.label);
    });
    const auto others = std::count_if(room.objects.begin(), room.objects.end(),
                                      [](const Object& o) { return !is_ceiling_object(o.label); });
    if (key == room.objects.end() || others < 2 ||
        static_cast<int>(room.objects.size()) > lm.meta.config.max_objects)
      continue;
    // A piece outside the model's value range cannot be fixed (the sampler refuses it).
    const ObjectCondition fixed = ObjectCondition::from_object(*key);
    if (!fits_bounds(lm.meta.bounds, fixed)) continue;
    Object mirror = *key;
    mirror.position.x = -mirror.position.x;
    mirror.position.z = -mirror.position.z;
    mirror.yaw = wrap_angle(static_cast<float>(mirror.yaw + M_PI));
    cases.push_back({*key, mirror, outside_distance(mirror, room.floor) <= cfg.outside_margin});
    SampleRequest q;
    q.floor = room.floor;
    q.n_objects = static_cast<int>(room.objects.size());
    q.condition.objects.push_back(fixed);
    requests.push_back(std::move(q));
  }
  KeyPieceStats st;
  Sampler sampler(lm, device);
  const std::vector<Layout> drawn = sample_in_chunks(sampler, requests, cfg).layouts;
  for (size_t j = 0; j < drawn.size(); ++j) {
    const Case& k = cases[j];
    bool hit = false, hit_mirror = false;
    for (size_t o = 1; o < drawn[j].objects.size(); ++o) {  // object 0 is the fixed piece
      const Object& x = drawn[j].objects[o];
      if (is_ceiling_object(x.label)) continue;
      hit = hit || overlap_area(x, k.piece) > cfg.collision_area;
      hit_mirror =
          hit_mirror || (k.mirror_on_floor && overlap_area(x, k.mirror) > cfg.collision_area);
    }
    ++st.rooms;
    st.overlapping += hit ? 1 : 0;
    st.mirror_rooms += k.mirror_on_floor ? 1 : 0;
    st.overlapping_mirror += hit_mirror ? 1 : 0;
  }
  return st;
}

const char* placement_name(Placement p) {
  switch (p) {
    case Placement::kChairAtTable:
      return "chair_at_table";
    case Placement::kNightstandByBed:
      return "nightstand_near_bed";
    case Placement::kTvFacedBySeat:
      return "sofa_faces_tv";
  }
  return "?";
}

double PlacementStats::rate() const {
  return share(met, rooms);
}

double PlacementStats::colliding_rate() const {
  return share(colliding, rooms);
}

namespace {

// Does `o` take part in relation p as the object placed, and does `partner` satisfy it?
bool placed_by(Placement p, const Object& o) {
  switch (p) {
    case Placement::kChairAtTable:
      return is_table_chair(o.label);
    case Placement::kNightstandByBed:
      return o.label == "nightstand";
    case Placement::kTvFacedBySeat:
      return o.label == "tv_stand";
  }
  return false;
}

bool meets(Placement p, const Object& o, const Object& partner) {
  switch (p) {
    case Placement::kChairAtTable:
      return chair_at(o, partner);
    case Placement::kNightstandByBed:
      return is_bed(partner.label) && nightstand_beside(o, partner);
    case Placement::kTvFacedBySeat:
      return (is_sofa(partner.label) || is_bed(partner.label)) && seat_faces_tv(partner, o);
  }
  return false;
}

}  // namespace

PlacementStats relation_placement(LoadedModel& lm, const std::vector<Layout>& rooms, Placement p,
                                  const SamplingConfig& cfg, const torch::Device& device) {
  std::vector<SampleRequest> requests;
  for (const Layout& room : rooms) {
    if (room.objects.empty() || static_cast<int>(room.objects.size()) > lm.meta.config.max_objects)
      continue;
    auto met = [&](const Object& o) {
      return std::any_of(room.objects.begin(), room.objects.end(), [&](const Object& partner) {
        return &partner != &o && meets(p, o, partner);
      });
    };
    const auto placed = std::find_if(room.objects.begin(), room.objects.end(),
                                     [&](const Object& o) { return placed_by(p, o) && met(o); });
    if (placed == room.objects.end()) continue;
    SampleRequest q;
    q.floor = room.floor;
    q.n_objects = static_cast<int>(room.objects.size());
    bool in_range = true;
    for (auto o = room.objects.begin(); o != room.objects.end(); ++o) {
      if (o == placed) continue;
      const ObjectCondition fixed = ObjectCondition::from_object(*o);
      in_range = in_range && fits_bounds(lm.meta.bounds, fixed);
      q.condition.objects.push_back(fixed);
    }
    if (!in_range) continue;
    ObjectCondition drawn;
    drawn.label = placed->label;
    q.condition.objects.push_back(drawn);
    requests.push_back(std::move(q));
  }
  PlacementStats st;
  if (requests.empty()) return st;
  Sampler sampler(lm, device);
  for (const Layout& l : sample_in_chunks(sampler, requests, cfg).layouts) {
    const Object& x = l.objects.back();  // the condition's order: the redrawn object is last
    bool met = false, hit = false;
    for (size_t i = 0; i + 1 < l.objects.size(); ++i) {
      const Object& o = l.objects[i];
      met = met || meets(p, x, o);
      hit = hit || (!is_ceiling_object(o.label) && overlap_area(x, o) > cfg.collision_area);
    }
    ++st.rooms;
    st.met += met ? 1 : 0;
    st.colliding += hit ? 1 : 0;
  }
  return st;
}

double CollisionFlagStats::rate() const {
  return rooms > 0 ? static_cast<double>(lower_on) / static_cast<double>(rooms) : 0.0;
}

CollisionFlagStats collision_flagging(LoadedModel& lm, const std::vector<Layout>& rooms,
                                      double collision_area, double outside_margin,
                                      const torch::Device& device) {
  Sampler sampler(lm, device);
  auto score = [&](const Layout& l, int i) {  // object i's log-likelihood given the rest
    return sampler.object_scores(l, {i}).at(0).log_likelihood;
  };
  CollisionFlagStats st;
  double gap_sum = 0;
  for (const Layout& room : rooms) {
    if (static_cast<int>(room.objects.size()) > lm.meta.config.max_objects) continue;
    std::vector<int> floor_objects;
    for (size_t i = 0; i < room.objects.size(); ++i) {
      if (!is_ceiling_object(room.objects[i].label)) floor_objects.push_back(static_cast<int>(i));
    }
    if (floor_objects.size() < 3) continue;
    auto area = [&](int i) { return footprint_area(room.objects[static_cast<size_t>(i)]); };
    const int big = *std::max_element(floor_objects.begin(), floor_objects.end(),
                                      [&](int a, int b) { return area(a) < area(b); });
    int small = -1;
    for (int i : floor_objects) {
      if (i != big && (small < 0 || area(i) < area(small))) small = i;
    }
    const Object& piece = room.objects[static_cast<size_t>(big)];
    Layout on = room, mirror = room;
    Object& moved = on.objects[static_cast<size_t>(small)];
    moved.position.x = piece.position.x;
    moved.position.z = piece.position.z;
    Object& away = mirror.objects[static_cast<size_t>(small)];
    away.position.x = -piece.position.x;
    away.position.z = -piece.position.z;
    bool usable = overlap_area(moved, piece) > collision_area &&
                  outside_distance(away, mirror.floor) <= outside_margin;
    for (int i : floor_objects) {
      usable =
          usable && (i == small ||
                     overlap_area(away, mirror.objects[static_cast<size_t>(i)]) <= collision_area);
    }
    if (!usable) continue;
    const double gap = score(mirror, small) - score(on, small);
    ++st.rooms;
    st.lower_on += gap > 0 ? 1 : 0;
    gap_sum += gap;
  }
  st.mean_gap = st.rooms > 0 ? gap_sum / static_cast<double>(st.rooms) : 0.0;
  return st;
}

double total_variation(const std::vector<double>& p, const std::vector<double>& q) {
  if (p.size() != q.size()) throw InputError("total_variation: sizes differ");
  double s = 0;
  for (size_t i = 0; i < p.size(); ++i) s += std::abs(p[i] - q[i]);
  return 0.5 * s;
}

}  // namespace cofs
