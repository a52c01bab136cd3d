// The built-in synthetic dataset: a floor plan per room (room_shape.cpp) furnished by
// interior-design rules per room type (this file), placed by the Furnisher.
//
// The programmes, in order of placement:
//   bedroom:    a bed (double 80%, single 13%, kids 7%) with its head against a wall, the
//               nightstands beside its head, wardrobes along walls, a TV stand on the
//               wall the bed faces, then a dressing table + seat, a desk + chair,
//               cabinets/shelves, a small table with chairs, a lounge corner, a bench at
//               the bed's foot; a ceiling or pendant lamp (over the bed or the room).
//   livingroom: a sofa group (sofa facing a TV stand across a coffee table, armchairs
//               angled towards the coffee table, side tables at the sofa's ends), often
//               a dining set, wall furniture, lamps.
//   diningroom: a dining set (table with 2-8 chairs facing it, pendant lamps over it),
//               often a sofa group (3D-FRONT dining rooms are mostly living-dining
//               rooms), sideboards and wine cabinets.
//   library:    bookshelves (often in rows) and shelves along walls, a desk with a chair,
//               a reading corner, a sofa with a coffee table, a tea table with chairs.
// The probabilities follow the class frequencies of 3D-FRONT after ATISS filtering. A room
// that ends up below the type's minimum object count or without its main furniture is
// drawn again from the same random stream; so is the rare room that fails check_layout.
#include "synth/synth.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <thread>

#include "core/error.h"
#include "core/seed.h"
#include "synth/furnisher.h"
#include "synth/room_shape.h"
#include "synth/rules.h"

namespace cofs {

namespace {

using synth::Candidate;
using synth::chance;
using synth::Frame;
using synth::Furnisher;
using synth::pick_weighted;
using synth::RoomShape;
using synth::sample_half_size;
using synth::SizeVariant;
using synth::u01;
using synth::uniform;
using synth::Wall;
using synth::wall_frame;

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 0xcbf29ce484222325ULL;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ULL;
  return h;
}

std::string scene_prefix(const std::string& room_type) {
  if (room_type == "bedroom") return "Bedroom";
  if (room_type == "livingroom") return "LivingRoom";
  if (room_type == "diningroom") return "DiningRoom";
  if (room_type == "library") return "Library";
  std::string p = room_type;
  p.erase(std::remove(p.begin(), p.end(), '_'), p.end());
  if (!p.empty()) p[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(p[0])));
  return p;
}

// The count drawn with probabilities p[0], p[1], ...
int pick_count(std::mt19937_64& rng, const std::vector<double>& p) {
  return static_cast<int>(pick_weighted(rng, p));
}

// The zone of depth `depth` behind an object (where a chair is pulled back).
Footprint back_zone(const Object& o, double depth) {
  Object r = o;
  r.yaw = wrap_angle(static_cast<float>(o.yaw + kPi));
  return Furnisher::front_zone(r, depth);
}

// Yaw whose front points from `from` to `to`.
double yaw_towards(Vec2 from, Vec2 to) {
  return std::atan2(to.x - from.x, to.z - from.z);
}

Vec2 centre_of(const Object& o) {
  return {o.position.x, o.position.z};
}

// Places a group built by `build(frame)` on a random wall: the frame's origin is on the
// wall, u along it, v into the room. `half_width` is the group's half extent along the
// wall; `corner` the probability of pushing it into a wall's end.
template <class Build>
bool place_wall_group(Furnisher& f, double half_width, double corner, int tries, Build build) {
  auto& rng = f.rng();
  const auto& walls = f.shape().walls;
  std::vector<double> weights(walls.size());
  for (size_t i = 0; i < walls.size(); ++i)
    weights[i] = std::max(0.0, walls[i].length - 2.0 * half_width - 0.02);
  const int group = f.new_group();
  for (int k = 0; k < tries; ++k) {
    const Wall& w = walls[pick_weighted(rng, weights)];
    const double room = w.length - 2.0 * half_width;
    if (room < 0.02) continue;
    double t;
    if (chance(rng, corner)) {
      const double g = uniform(rng, 0.0, 0.03);
      t = chance(rng, 0.5) ? half_width + g : w.length - half_width - g;
    } else {
      t = half_width + 0.01 + u01(rng) * (room - 0.02);
    }
    const std::vector<Candidate> members = build(wall_frame(w, t));
    if (!members.empty() && f.try_add(members, group)) return true;
  }
  return false;
}

// Places a free-standing group built by `build(frame)` with its origin at a random floor
// point (near `centre` when `near` > 0) and a yaw aligned with the room's axes.
template <class Build>
bool place_free_group(Furnisher& f, int tries, Vec2 centre, double near, Build build) {
  auto& rng = f.rng();
  const RoomShape& s = f.shape();
  const int group = f.new_group();
  for (int k = 0; k < tries; ++k) {
    Vec2 p;
    if (near > 0 && k < tries / 2) {
      p = {centre.x + uniform(rng, -near, near), centre.z + uniform(rng, -near, near)};
    } else {
      p = {uniform(rng, -0.5 * s.width, 0.5 * s.width),
           uniform(rng, -0.5 * s.depth, 0.5 * s.depth)};
    }
    if (!s.contains(p)) continue;
    const double yaw = 0.5 * kPi * static_cast<double>(synth::uniform_int(rng, 0, 3));
    const std::vector<Candidate> members = build(Frame{p, yaw});
    if (!members.empty() && f.try_add(members, group)) return true;
  }
  return false;
}

// Ceiling or pendant lamps: `n_ceiling` / `n_pendant` over the given spots.
void place_lamp_near(Furnisher& f, const std::string& label, Vec2 c, double jitter) {
  auto& rng = f.rng();
  for (int k = 0; k < 6; ++k) {
    const Vec2 p = {c.x + uniform(rng, -jitter, jitter), c.z + uniform(rng, -jitter, jitter)};
    if (f.place_lamp(label, p) >= 0) return;
  }
}

SizeVariant seat_variant(const std::string& seat) {
  return seat == "lounge_chair" ? SizeVariant::kOffice : SizeVariant::kDefault;
}

// A seat (chair, stool) in front of a wall piece (desk, dressing table), facing it.
Candidate seat_in_front(Furnisher& f, const Frame& fr, const std::string& label, Vec3 half,
                        double piece_front_v) {
  auto& rng = f.rng();
  const double u = uniform(rng, -0.12, 0.12);
  const double v = piece_front_v + uniform(rng, 0.0, 0.1) + half.z;
  const bool square = label == "stool";
  const double yaw = fr.yaw + kPi + (square ? 0.0 : uniform(rng, -0.2, 0.2));
  Candidate c{Furnisher::make(label, half, fr.at(u, v), yaw), {}};
  c.zones.push_back(back_zone(c.obj, 0.3));
  return c;
}

// A piece against a wall with a seat in front of it (desk + chair, dressing table +
// stool). seat empty = no seat.
bool place_piece_with_seat(Furnisher& f, const std::string& piece, const std::string& seat,
                           double corner) {
  auto& rng = f.rng();
  if (f.slots_left() < (seat.empty() ? 1 : 2)) return false;
  const Vec3 ph = sample_half_size(piece, rng);
  const Vec3 sh = seat.empty() ? Vec3{} : sample_half_size(seat, rng, seat_variant(seat));
  return place_wall_group(f, ph.x, corner, 40, [&](const Frame& fr) {
    const double gap = uniform(rng, 0.0, 0.03);
    std::vector<Candidate> m;
    m.push_back({Furnisher::make(piece, ph, fr.at(0, gap + ph.z), fr.yaw), {}});
    if (seat.empty()) {
      m[0].zones.push_back(Furnisher::front_zone(m[0].obj, 0.6));
    } else {
      m.push_back(seat_in_front(f, fr, seat, sh, gap + 2 * ph.z));
    }
    return m;
  });
}

// ---------------------------------------------------------------------------------
// Bedroom.

bool furnish_bedroom(Furnisher& f) {
  auto& rng = f.rng();
  const RoomShape& s = f.shape();
  const size_t kind = pick_weighted(rng, {0.80, 0.13, 0.07});
  const std::string bed_label = kind == 0 ? "double_bed" : kind == 1 ? "single_bed" : "kids_bed";
  const Vec3 bh = sample_half_size(bed_label, rng);

  // The bed: head against a wall with room at its foot; single beds often in a corner,
  // some single-bed rooms have twin beds with a nightstand between them.
  const bool twin = kind == 1 && chance(rng, 0.2);
  const Vec3 nh = sample_half_size("nightstand", rng);
  const double ns_gap = uniform(rng, 0.02, 0.08);
  const double mid = twin ? 2 * (nh.x + ns_gap) : 0.0;  // between twin beds
  const double bed_u = twin ? bh.x + 0.5 * mid : 0.0;   // bed centres at +-bed_u
  const double half_width = bed_u + bh.x;
  const int bed_group = f.new_group();
  std::vector<double> weights;
  for (const Wall& w : s.walls) {
    const bool fits = w.length >= 2 * half_width + 0.1;
    weights.push_back(fits ? w.length * w.length : 0.0);
  }
  int bed = -1;
  Frame bed_frame;
  double bed_gap = 0;
  int blocked_side = 0;  // -1 / +1: that side of the bed is against a wall
  for (int k = 0; k < 60 && bed < 0; ++k) {
    const Wall& w = s.walls[pick_weighted(rng, weights)];
    const double free_len = w.length - 2 * half_width;
    if (free_len < 0) continue;
    int side = 0;
    double t;
    if (kind != 0 && !twin && chance(rng, 0.45)) {
      side = chance(rng, 0.5) ? -1 : 1;
      const double g = uniform(rng, 0.0, 0.03);
      t = side < 0 ? half_width + g : w.length - half_width - g;
    } else {
      t = 0.5 * w.length + (u01(rng) - 0.5) * 0.5 * free_len;
    }
    const Frame fr = wall_frame(w, t);
    const double gap = uniform(rng, 0.0, 0.03);
    std::vector<Candidate> beds;
    for (double u : twin ? std::vector<double>{-bed_u, bed_u} : std::vector<double>{0.0}) {
      Candidate c{Furnisher::make(bed_label, bh, fr.at(u, gap + bh.z), fr.yaw), {}};
      c.zones.push_back(Furnisher::front_zone(c.obj, 0.55));
      if (!s.contains(c.zones.back())) break;
      beds.push_back(std::move(c));
    }
    if (beds.size() != (twin ? 2u : 1u)) continue;
    if (f.try_add(beds, bed_group)) {
      bed = f.count() - 1;
      bed_frame = fr;
      bed_gap = gap;
      blocked_side = side;
    }
  }
  if (bed < 0) return false;
  const Object bed_obj = f.placed()[static_cast<size_t>(bed)].obj;

  // Nightstands beside the head(s), one model for all.
  const int n_ns =
      kind == 0 ? pick_count(rng, {0.1, 0.2, 0.7}) : pick_count(rng, {0.35, 0.5, 0.15});
  std::vector<double> spots;  // u of each nightstand
  const double outer = half_width + ns_gap + nh.x;
  if (twin) spots.push_back(0.0);
  if (n_ns == 2) spots.insert(spots.end(), {-outer, outer});
  if (n_ns == 1) {
    int side = chance(rng, 0.5) ? -1 : 1;
    if (side == blocked_side) side = -side;
    if (!twin) spots.push_back(side * outer);
  }
  if (blocked_side != 0) {
    spots.erase(std::remove(spots.begin(), spots.end(), blocked_side * outer), spots.end());
  }
  for (double u : spots) {
    const double v = uniform(rng, 0.0, 0.03) + nh.z;
    f.try_add(Candidate{Furnisher::make("nightstand", nh, bed_frame.at(u, v), bed_frame.yaw), {}},
              bed_group);
  }

  // A bench at the bed's foot.
  if (chance(rng, 0.04)) {
    const Vec3 sh = sample_half_size("stool", rng, SizeVariant::kBench);
    const double v = bed_gap + 2 * bh.z + uniform(rng, 0.05, 0.15) + sh.z;
    f.try_add(
        Candidate{Furnisher::make("stool", sh, bed_frame.at(twin ? -bed_u : 0.0, v), bed_frame.yaw),
                  {}},
        bed_group);
  }

  // Wardrobes.
  const int n_wardrobes = pick_count(rng, {0.15, 0.65, 0.2});
  for (int i = 0; i < n_wardrobes; ++i) {
    f.place_on_wall("wardrobe", sample_half_size("wardrobe", rng), 0.6, 0.55);
  }

  // A TV stand on the wall the bed faces, in line with the bed.
  if (chance(rng, 0.42) && f.slots_left() > 0) {
    const Vec3 th = sample_half_size("tv_stand", rng);
    const Vec2 front = front_direction(bed_obj.yaw);
    const Vec2 bc = centre_of(bed_obj);
    bool done = false;
    const int group = f.new_group();
    // In line with the bed first, then anywhere on such a wall within 40 degrees of the
    // bed's axis; no TV when there is no such spot.
    for (int k = 0; k < 12 && !done; ++k) {
      for (const Wall& w : s.walls) {
        if (done || w.normal.x * front.x + w.normal.z * front.z > -0.99 || w.length < 2 * th.x)
          continue;
        double t = (bc.x - w.a.x) * w.dir.x + (bc.z - w.a.z) * w.dir.z;
        if (k > 0) t = th.x + u01(rng) * (w.length - 2 * th.x);
        if (t < th.x || t > w.length - th.x) continue;
        const Frame fr = wall_frame(w, t);
        Candidate c{
            Furnisher::make("tv_stand", th, fr.at(0, uniform(rng, 0.0, 0.03) + th.z), fr.yaw), {}};
        const Vec2 to = {c.obj.position.x - bc.x, c.obj.position.z - bc.z};
        if (front.x * to.x + front.z * to.z < std::cos(40.0 * kPi / 180.0) * std::hypot(to.x, to.z))
          continue;
        c.zones.push_back(Furnisher::front_zone(c.obj, 0.5));
        done = f.try_add(c, group);
      }
    }
  }

  // A dressing table with its seat.
  if (chance(rng, 0.16)) {
    const size_t k = pick_weighted(rng, {0.35, 0.4, 0.1, 0.15});
    const char* seat = k == 0 ? "dressing_chair" : k == 1 ? "stool" : k == 2 ? "chair" : "";
    place_piece_with_seat(f, "dressing_table", seat, 0.3);
  }
  // A desk with a chair.
  if (chance(rng, 0.15)) place_piece_with_seat(f, "desk", chance(rng, 0.92) ? "chair" : "", 0.35);

  // Storage along the walls.
  if (chance(rng, 0.2)) f.place_on_wall("cabinet", sample_half_size("cabinet", rng), 0.4, 0.3);
  if (chance(rng, 0.1)) f.place_on_wall("shelf", sample_half_size("shelf", rng), 0.3, 0.3);
  if (chance(rng, 0.07)) f.place_on_wall("bookshelf", sample_half_size("bookshelf", rng), 0.4, 0.4);
  if (chance(rng, kind == 2 ? 0.6 : 0.015)) {
    f.place_on_wall("children_cabinet", sample_half_size("children_cabinet", rng), 0.4, 0.4);
  }

  // A small table with chairs (a tea or work corner).
  if (chance(rng, 0.13) && f.slots_left() > 0) {
    const Vec3 tbh = sample_half_size("table", rng);
    const int seats = std::min(f.slots_left() - 1, pick_count(rng, {0.35, 0.45, 0.2}));
    const std::string seat = chance(rng, 0.8) ? "chair" : "armchair";
    const Vec3 ch = sample_half_size(seat, rng);
    place_free_group(f, 40, s.main_centre, 0.0, [&](const Frame& fr) {
      std::vector<Candidate> m;
      m.push_back({Furnisher::make("table", tbh, fr.origin, fr.yaw), {}});
      for (int i = 0; i < seats; ++i) {
        const double side = i == 0 ? -1.0 : 1.0;
        const double v = side * (tbh.z + uniform(rng, 0.02, 0.1) + ch.z);
        const Vec2 p = fr.at(0, v);
        m.push_back({Furnisher::make(seat, ch, p, yaw_towards(p, fr.origin)), {}});
      }
      return m;
    });
  }

  // A lounge corner: a sofa or armchair against a wall, maybe with a coffee table.
  if (chance(rng, 0.05) && f.slots_left() > 0) {
    const std::string seat = chance(rng, 0.5) ? "sofa" : "armchair";
    const Vec3 sh = sample_half_size(seat, rng);
    const bool table = chance(rng, 0.45) && f.slots_left() > 1;
    const Vec3 ch = sample_half_size("coffee_table", rng);
    place_wall_group(f, sh.x, 0.3, 40, [&](const Frame& fr) {
      std::vector<Candidate> m;
      const double gap = uniform(rng, 0.0, 0.05);
      m.push_back({Furnisher::make(seat, sh, fr.at(0, gap + sh.z), fr.yaw), {}});
      if (table) {
        m.push_back(
            {Furnisher::make("coffee_table", ch,
                             fr.at(0, gap + 2 * sh.z + uniform(rng, 0.3, 0.45) + ch.z), fr.yaw),
             {}});
      }
      m[0].zones.push_back(Furnisher::front_zone(m[0].obj, table ? 0.6 + 2 * ch.z : 0.6));
      return m;
    });
  }

  // Lamps: one ceiling or pendant lamp over the room or the bed; sometimes both.
  const size_t lamp = pick_weighted(rng, {0.55, 0.39, 0.06});
  const Vec2 bed_spot = bed_frame.at(0, bed_gap + bh.z * uniform(rng, 1.0, 1.4));
  for (int i = 0; i < 2; ++i) {
    const bool pendant = (i == 0) ? lamp == 0 : lamp == 1;
    if (i == 0 && lamp == 2) continue;
    if (i == 1 && !chance(rng, 0.15)) continue;
    if (pendant && chance(rng, 0.5)) {
      place_lamp_near(f, "pendant_lamp", bed_spot, 0.05);
    } else {
      place_lamp_near(f, pendant ? "pendant_lamp" : "ceiling_lamp", s.main_centre, 0.15);
    }
  }
  return true;
}

// ---------------------------------------------------------------------------------
// Living and dining rooms.

struct SofaGroupResult {
  bool ok = false;
  Vec2 centre;  // between the sofa and what it faces (for a lamp)
};

// A sofa facing a TV stand (or, without TV, against a wall) across a coffee table, with
// armchairs, a second sofa and side tables around.
SofaGroupResult place_sofa_group(Furnisher& f, double p_tv, double p_extra) {
  auto& rng = f.rng();
  const RoomShape& s = f.shape();
  SofaGroupResult res;
  if (f.slots_left() < 1) return res;
  const size_t k = pick_weighted(rng, {0.62, 0.15, 0.13, 0.05, 0.05});
  const char* kinds[] = {"multi_seat_sofa", "l_shaped_sofa", "loveseat_sofa", "chaise_longue_sofa",
                         "lazy_sofa"};
  const std::string sofa = kinds[k];
  const Vec3 sh = sample_half_size(sofa, rng);
  const bool tv = chance(rng, p_tv) && f.slots_left() >= 2;
  const Vec3 th = sample_half_size("tv_stand", rng, SizeVariant::kLiving);
  const bool table = chance(rng, 0.85) && f.slots_left() >= (tv ? 3 : 2);
  const Vec3 ch = sample_half_size("coffee_table", rng,
                                   chance(rng, 0.2) ? SizeVariant::kRound : SizeVariant::kLiving);
  const double half_width = std::max<double>(sh.x, tv ? th.x : 0.0);

  std::vector<double> weights;
  for (const Wall& w : s.walls) weights.push_back(std::max(0.0, w.length - 2 * half_width - 0.1));
  const int group = f.new_group();
  Frame S;  // sofa frame: origin at the sofa centre, +v = the sofa's front
  double table_v = 0;
  for (int attempt = 0; attempt < 80 && !res.ok; ++attempt) {
    const Wall& w = s.walls[pick_weighted(rng, weights)];
    const double room = w.length - 2 * half_width;
    if (room < 0) continue;
    const double t = half_width + room * (0.5 + (u01(rng) - 0.5) * 0.7);
    const Frame W = wall_frame(w, t);
    const double depth = s.ray(W.at(0, 0.001), w.normal);
    const double gap = uniform(rng, 0.0, 0.04);
    std::vector<Candidate> m;
    double view = 0;  // from the sofa front to the TV front
    if (tv) {
      const double tv_front = gap + 2 * th.z;
      const double against = depth - 0.02 - 2 * sh.z - tv_front;  // sofa back to the far wall
      double v_s;
      if (against >= 2.1 && against <= 4.2 && chance(rng, 0.7)) {
        v_s = depth - uniform(rng, 0.0, 0.04) - sh.z;
      } else {
        v_s = tv_front + uniform(rng, 2.2, 3.4) + sh.z;
        if (v_s + sh.z > depth - 0.6) continue;  // no walkway behind the sofa
      }
      S = Frame{W.at(0, v_s), W.yaw + kPi};
      view = v_s - sh.z - tv_front;
      Candidate tvc{Furnisher::make("tv_stand", th, W.at(0, gap + th.z), W.yaw), {}};
      // Keep the view free: the zone between the TV and the sofa.
      const Vec2 zc = W.at(0, tv_front + 0.5 * view);
      tvc.zones.push_back(footprint(zc, std::max<double>(sh.x, th.x), 0.5 * view, W.yaw));
      m.push_back({Furnisher::make(sofa, sh, S.origin, S.yaw), {}});
      m.push_back(std::move(tvc));
    } else {
      S = Frame{W.at(0, gap + sh.z), W.yaw};
      Candidate sc{Furnisher::make(sofa, sh, S.origin, S.yaw), {}};
      sc.zones.push_back(Furnisher::front_zone(sc.obj, 0.6 + (table ? 0.5 + 2 * ch.z : 0.3)));
      if (!s.contains(sc.zones.back())) continue;
      m.push_back(std::move(sc));
      view = 1.8;
    }
    if (table) {
      const double g = uniform(rng, 0.3, 0.5);
      table_v = sh.z + g + ch.z;
      if (tv && view - g - 2 * ch.z < 0.6) continue;  // no walkway between table and TV
      m.push_back({Furnisher::make("coffee_table", ch, S.at(0, table_v), S.yaw), {}});
    } else {
      table_v = sh.z + 0.7;
    }
    if (f.try_add(m, group)) {
      res.ok = true;
      res.centre = S.at(0, tv ? sh.z + 0.5 * view : table_v);
    }
  }
  if (!res.ok) return res;

  // Around the coffee table: armchairs (or a second sofa) facing it.
  const Vec2 focus = S.at(0, table_v);
  const int n_arm = pick_count(rng, {0.45, 0.3, 0.25});
  const bool second_sofa = chance(rng, 0.15 * p_extra);
  const std::string arm = chance(rng, 0.7) ? "armchair" : "lounge_chair";
  const Vec3 ah = sample_half_size(arm, rng);
  const double first_side = chance(rng, 0.5) ? -1.0 : 1.0;
  for (int i = 0; i < std::max(n_arm, second_sofa ? 1 : 0); ++i) {
    const double side = i == 0 ? first_side : -first_side;
    const bool is_sofa = second_sofa && i == 0;
    const std::string label =
        is_sofa ? (chance(rng, 0.7) ? "loveseat_sofa" : "multi_seat_sofa") : arm;
    const Vec3 h = is_sofa ? sample_half_size(label, rng) : ah;
    for (int tryi = 0; tryi < 6; ++tryi) {
      const double u = side * (std::max<double>(ch.x, 0.3) + uniform(rng, 0.3, 0.5) + h.z);
      const double v = table_v + (is_sofa ? 0.0 : uniform(rng, 0.0, 0.45));
      const Vec2 p = S.at(u, v);
      const double yaw = yaw_towards(p, focus) + (is_sofa ? 0.0 : uniform(rng, -0.12, 0.12));
      if (f.try_add(Candidate{Furnisher::make(label, h, p, yaw), {}}, group)) break;
    }
  }
  // Side tables at the sofa's ends, back-aligned.
  const bool round = chance(rng, 0.4);
  const std::string st = round ? "round_end_table" : "corner_side_table";
  const Vec3 sth = sample_half_size(st, rng);
  for (double side : {-1.0, 1.0}) {
    if (!chance(rng, 0.42)) continue;
    const double u = side * (sh.x + uniform(rng, 0.03, 0.12) + sth.x);
    const double v = -sh.z + sth.z + uniform(rng, 0.0, 0.05);
    f.try_add(Candidate{Furnisher::make(st, sth, S.at(u, v), S.yaw), {}}, group);
  }
  return res;
}

struct DiningResult {
  bool ok = false;
  Object table;
};

// A dining table with chairs around it, facing it; pendant lamps over it.
DiningResult place_dining_group(Furnisher& f, bool centred) {
  auto& rng = f.rng();
  const RoomShape& s = f.shape();
  DiningResult res;
  const double area = s.area();
  int seats;
  if (area < 14) {
    seats = 2 * pick_count(rng, {0, 0.25, 0.65, 0.1});
  } else if (area < 25) {
    seats = 2 * pick_count(rng, {0, 0.05, 0.5, 0.35, 0.1});
  } else {
    seats = 2 * pick_count(rng, {0, 0.03, 0.3, 0.47, 0.2});
  }
  const bool round = chance(rng, 0.25) && seats <= 6;
  const bool ends6 = chance(rng, 0.3);
  const Vec3 chh = sample_half_size("dining_chair", rng);
  // Table long axis along the main rectangle's long axis (mostly).
  const double axis_yaw = (s.main_hx >= s.main_hz) == chance(rng, 0.8) ? 0.0 : 0.5 * kPi;

  for (; seats >= 2 && !res.ok; seats -= 2) {
    if (seats + 1 > f.slots_left()) continue;
    Vec3 th = sample_half_size("dining_table", rng);
    // Chair spots in the table frame: (u, v, yaw).
    struct Spot {
      double u, v, yaw;
    };
    std::vector<Spot> spots;
    const double g = uniform(rng, 0.02, 0.1);
    if (round) {
      th.x = th.z =
          static_cast<float>(seats <= 4 ? uniform(rng, 0.45, 0.55) : uniform(rng, 0.6, 0.72));
      const double r = th.x + g + chh.z;
      const double a0 = chance(rng, 0.5) ? 0.0 : kPi / seats;
      for (int i = 0; i < seats; ++i) {
        const double a = a0 + 2 * kPi * i / seats;
        spots.push_back({r * std::sin(a), r * std::cos(a), a + kPi});
      }
    } else {
      int per_side = seats / 2, ends = 0;
      if (seats == 2)
        th.x = static_cast<float>(uniform(rng, 0.4, 0.55)),
        th.z = static_cast<float>(uniform(rng, 0.35, 0.42));
      if (seats == 6 && ends6)
        per_side = 2, ends = 2, th.x = static_cast<float>(uniform(rng, 0.65, 0.8));
      if (seats == 6 && !ends6)
        th.x = static_cast<float>(uniform(rng, 0.85, 1.0)),
        th.z = static_cast<float>(uniform(rng, 0.42, 0.5));
      if (seats == 8)
        per_side = 3, ends = 2, th.x = static_cast<float>(uniform(rng, 1.1, 1.3)),
        th.z = static_cast<float>(uniform(rng, 0.45, 0.55));
      const double spacing = 2.0 * th.x / per_side;
      for (int side : {-1, 1}) {
        for (int i = 0; i < per_side; ++i) {
          const double u = (i - 0.5 * (per_side - 1)) * spacing;
          spots.push_back({u, side * (th.z + g + chh.z), side < 0 ? 0.0 : kPi});
        }
      }
      for (int i = 0; i < ends; ++i) {
        const double side = i == 0 ? -1.0 : 1.0;
        spots.push_back({side * (th.x + g + chh.z), 0.0, side < 0 ? 0.5 * kPi : -0.5 * kPi});
      }
    }
    double ext_u = th.x, ext_v = th.z;
    for (const Spot& sp : spots) {
      ext_u = std::max(ext_u, std::abs(sp.u) + chh.z);
      ext_v = std::max(ext_v, std::abs(sp.v) + chh.z);
    }
    const double yaw = round ? 0.0 : axis_yaw;
    const int group = f.new_group();
    for (int attempt = 0; attempt < 70 && !res.ok; ++attempt) {
      Vec2 c;
      if (centred && attempt < 25) {
        c = {s.main_centre.x + uniform(rng, -0.4, 0.4), s.main_centre.z + uniform(rng, -0.4, 0.4)};
      } else {
        c = {uniform(rng, -0.5 * s.width, 0.5 * s.width),
             uniform(rng, -0.5 * s.depth, 0.5 * s.depth)};
      }
      const Frame fr{c, yaw};
      std::vector<Candidate> m;
      Candidate tc{Furnisher::make("dining_table", th, c, yaw), {}};
      // Room to pull the chairs back and walk around.
      tc.zones.push_back(footprint(c, ext_u + 0.3, ext_v + 0.3, yaw));
      m.push_back(std::move(tc));
      for (const Spot& sp : spots) {
        m.push_back({Furnisher::make("dining_chair", chh, fr.at(sp.u, sp.v), yaw + sp.yaw), {}});
      }
      if (f.try_add(m, group)) {
        res.ok = true;
        res.table = m[0].obj;
      }
    }
  }
  if (!res.ok) return res;
  // Pendant lamps over the table, along its long axis.
  const int n_lamps = pick_count(rng, {0.1, 0.6, 0.2, 0.1});
  const Vec3 lh = sample_half_size("pendant_lamp", rng);
  const Frame fr{centre_of(res.table), res.table.yaw};
  const double spread = std::min(0.7, 2.0 * res.table.half_size.x / std::max(1, n_lamps));
  for (int i = 0; i < n_lamps; ++i) {
    Object o =
        Furnisher::make("pendant_lamp", lh, fr.at((i - 0.5 * (n_lamps - 1)) * spread, 0), 0.0);
    o.position.y = static_cast<float>(f.ceiling_height() - lh.y);
    f.try_add(Candidate{o, {}}, f.new_group());
  }
  if (n_lamps == 0) f.place_lamp("ceiling_lamp", fr.origin);
  return res;
}

// Wall furniture of living and dining rooms.
void place_living_extras(Furnisher& f, bool dining) {
  auto& rng = f.rng();
  struct Extra {
    const char* label;
    double p_living, p_dining, clear;
  };
  const Extra extras[] = {
      {"cabinet", 0.35, 0.5, 0.5},        {"wine_cabinet", 0.15, 0.35, 0.5},
      {"bookshelf", 0.15, 0.08, 0.5},     {"shelf", 0.18, 0.12, 0.4},
      {"console_table", 0.15, 0.12, 0.5}, {"wardrobe", 0.05, 0.04, 0.6},
      {"cabinet", 0.15, 0.2, 0.5},        {"wine_cabinet", 0.0, 0.1, 0.5},
  };
  for (const Extra& e : extras) {
    if (!chance(rng, dining ? e.p_dining : e.p_living)) continue;
    f.place_on_wall(e.label, sample_half_size(e.label, rng, SizeVariant::kLiving), e.clear, 0.35);
  }
  if (chance(rng, 0.05)) {
    place_piece_with_seat(f, "desk", chance(rng, 0.5) ? "dining_chair" : "chinese_chair", 0.3);
  }
  // Loose seats: a stool, a lounge chair or a lazy sofa in a free spot facing the room.
  const char* loose[] = {"stool", "lounge_chair", "chinese_chair", "lazy_sofa", "armchair"};
  const double p_loose[] = {0.12, 0.08, 0.06, 0.04, 0.08};
  for (int i = 0; i < 5; ++i) {
    if (!chance(rng, p_loose[i])) continue;
    f.place_on_wall(loose[i], sample_half_size(loose[i], rng), 0.4, 0.3, 20);
  }
}

bool furnish_living(Furnisher& f, bool dining_room) {
  auto& rng = f.rng();
  const RoomShape& s = f.shape();
  const double area = s.area();
  bool has_sofa_group = !dining_room || (area >= 18 && chance(rng, 0.65));
  const bool has_dining = dining_room || (area >= 18 && chance(rng, 0.6));
  SofaGroupResult sofa;
  DiningResult table;
  if (dining_room) {
    table = place_dining_group(f, true);
    if (!table.ok) return false;
    if (has_sofa_group) sofa = place_sofa_group(f, 0.55, 0.6);
  } else {
    sofa = place_sofa_group(f, 0.82, 1.0);
    if (!sofa.ok) return false;
    if (has_dining) table = place_dining_group(f, false);
  }
  place_living_extras(f, dining_room);
  // Lamps over the sitting area and elsewhere.
  if (sofa.ok) {
    const size_t k = pick_weighted(rng, {0.55, 0.25, 0.2});
    if (k < 2) place_lamp_near(f, k == 0 ? "ceiling_lamp" : "pendant_lamp", sofa.centre, 0.1);
  }
  if (!table.ok || chance(rng, 0.25)) {
    place_lamp_near(f, chance(rng, 0.6) ? "ceiling_lamp" : "pendant_lamp", s.main_centre, 0.3);
  }
  return true;
}

// ---------------------------------------------------------------------------------
// Library (study).

bool furnish_library(Furnisher& f) {
  auto& rng = f.rng();
  const RoomShape& s = f.shape();
  // Rows of identical bookshelves along walls.
  const int rows = pick_count(rng, {0.2, 0.55, 0.25});
  for (int r = 0; r < rows; ++r) {
    const std::string label = chance(rng, 0.8) ? "bookshelf" : "shelf";
    const Vec3 h = sample_half_size(label, rng);
    const int n = std::min(f.slots_left(), 1 + pick_count(rng, {0.45, 0.35, 0.2}));
    if (n <= 0) break;
    place_wall_group(f, n * h.x, 0.5, 40, [&](const Frame& fr) {
      std::vector<Candidate> m;
      const double gap = uniform(rng, 0.0, 0.03);
      for (int i = 0; i < n; ++i) {
        Candidate c{Furnisher::make(label, h, fr.at((2 * i - (n - 1)) * h.x, gap + h.z), fr.yaw),
                    {}};
        c.zones.push_back(Furnisher::front_zone(c.obj, 0.5));
        m.push_back(std::move(c));
      }
      return m;
    });
  }
  // A desk with a chair: against a wall, or free-standing with the chair behind it
  // (between desk and wall) so that the user faces the room.
  if (chance(rng, 0.8)) {
    // (3D-FUTURE files office chairs under lounge_chair.)
    const size_t k = pick_weighted(rng, {0.25, 0.2, 0.45, 0.1});
    const char* seat = k == 0   ? "dining_chair"
                       : k == 1 ? "chinese_chair"
                       : k == 2 ? "lounge_chair"
                                : "armchair";
    if (chance(rng, 0.55)) {
      place_piece_with_seat(f, "desk", seat, 0.3);
    } else if (f.slots_left() >= 2) {
      const Vec3 dh = sample_half_size("desk", rng);
      const Vec3 ch = sample_half_size(seat, rng, seat_variant(seat));
      place_wall_group(f, dh.x, 0.1, 40, [&](const Frame& fr) {
        const double chair_v = uniform(rng, 0.35, 0.6) + ch.z;
        const double desk_v = chair_v + ch.z + uniform(rng, 0.0, 0.08) + dh.z;
        std::vector<Candidate> m;
        m.push_back({Furnisher::make("desk", dh, fr.at(0, desk_v), fr.yaw + kPi), {}});
        m.push_back({Furnisher::make(seat, ch, fr.at(uniform(rng, -0.1, 0.1), chair_v),
                                     fr.yaw + uniform(rng, -0.15, 0.15)),
                     {}});
        // Walkway behind the chair and in front of the desk.
        m[1].zones.push_back(back_zone(m[1].obj, 0.3));
        m[0].zones.push_back(back_zone(m[0].obj, 0.5));
        return m;
      });
    }
  }
  // A reading corner: an armchair or lounge chair with a side table.
  if (chance(rng, 0.35) && f.slots_left() > 0) {
    const std::string seat = chance(rng, 0.6) ? "armchair" : "lounge_chair";
    const Vec3 ah = sample_half_size(seat, rng);
    const bool side = chance(rng, 0.6) && f.slots_left() > 1;
    const std::string st = chance(rng, 0.5) ? "round_end_table" : "corner_side_table";
    const Vec3 sth = sample_half_size(st, rng);
    place_wall_group(f, ah.x + (side ? 2 * sth.x + 0.1 : 0.0), 0.5, 40, [&](const Frame& fr) {
      std::vector<Candidate> m;
      const double off = side ? -(sth.x + 0.05) : 0.0;
      const double v = uniform(rng, 0.05, 0.2) + ah.z;
      m.push_back(
          {Furnisher::make(seat, ah, fr.at(off, v), fr.yaw + uniform(rng, -0.35, 0.35)), {}});
      m[0].zones.push_back(Furnisher::front_zone(m[0].obj, 0.5));
      if (side) {
        m.push_back(
            {Furnisher::make(st, sth, fr.at(off + ah.x + 0.1 + sth.x, 0.02 + sth.z), fr.yaw), {}});
      }
      return m;
    });
  }
  // A sofa with a coffee table.
  if (chance(rng, 0.3)) place_sofa_group(f, 0.0, 0.3);
  // A tea table with Chinese chairs.
  if (chance(rng, 0.12) && f.slots_left() >= 3) {
    const Vec3 th = sample_half_size("coffee_table", rng, SizeVariant::kRound);
    const Vec3 ch = sample_half_size("chinese_chair", rng);
    place_free_group(f, 40, s.main_centre, 0.5, [&](const Frame& fr) {
      std::vector<Candidate> m;
      m.push_back({Furnisher::make("coffee_table", th, fr.origin, fr.yaw), {}});
      for (double side : {-1.0, 1.0}) {
        const Vec2 p = fr.at(side * (th.x + uniform(rng, 0.05, 0.15) + ch.z), 0);
        m.push_back({Furnisher::make("chinese_chair", ch, p, yaw_towards(p, fr.origin)), {}});
      }
      return m;
    });
  }
  struct Extra {
    const char* label;
    double p, clear;
  };
  const Extra extras[] = {{"cabinet", 0.3, 0.4},
                          {"shelf", 0.25, 0.3},
                          {"console_table", 0.08, 0.4},
                          {"wine_cabinet", 0.04, 0.4},
                          {"wardrobe", 0.05, 0.6}};
  for (const Extra& e : extras) {
    if (chance(rng, e.p)) f.place_on_wall(e.label, sample_half_size(e.label, rng), e.clear, 0.35);
  }
  if (chance(rng, 0.05)) place_piece_with_seat(f, "dressing_table", "dressing_chair", 0.3);
  if (chance(rng, 0.1)) f.place_on_wall("stool", sample_half_size("stool", rng), 0.3, 0.3, 20);
  // Lamps.
  place_lamp_near(f, chance(rng, 0.5) ? "ceiling_lamp" : "pendant_lamp", s.main_centre, 0.2);
  if (chance(rng, 0.1)) place_lamp_near(f, "pendant_lamp", s.main_centre, 0.8);
  return true;
}

bool main_furniture_present(const std::string& room_type, const Layout& l) {
  auto has = [&](std::initializer_list<const char*> labels) {
    for (const Object& o : l.objects) {
      for (const char* x : labels) {
        if (o.label == x) return true;
      }
    }
    return false;
  };
  if (room_type == "bedroom") return has({"double_bed", "single_bed", "kids_bed"});
  if (room_type == "livingroom")
    return has(
        {"multi_seat_sofa", "l_shaped_sofa", "loveseat_sofa", "chaise_longue_sofa", "lazy_sofa"});
  if (room_type == "diningroom") return has({"dining_table"}) && has({"dining_chair"});
  return true;
}

// Datasets store the floor as triangles; readers rebuild it by a polygon union, which
// (Boost.Geometry, in rare near-degenerate configurations) can lose a triangle. A floor
// that does not come back whole is drawn again.
bool survives_triangles(const FloorPlan& floor) {
  std::vector<std::array<double, 3>> v;
  std::vector<std::array<int64_t, 3>> f;
  floor.to_triangles(v, f);
  try {
    return std::abs(FloorPlan::from_triangles(v, f, floor.centroid).area() - floor.area()) < 1e-4;
  } catch (const InputError&) {
    return false;
  }
}

}  // namespace

Layout synth_room(const RoomType& rt, uint64_t seed, uint64_t index) {
  std::mt19937_64 rng(splitmix64(splitmix64(splitmix64(seed) ^ fnv1a(rt.name)) ^ index));
  const std::string scene_id = scene_prefix(rt.name) + "-" + std::to_string(index);
  // World position of the floor's bounding-box centre: ATISS floors are in house
  // coordinates, not centred.
  const Vec3 centroid = {static_cast<float>(std::round(uniform(rng, -8, 8) * 100) / 100), 0.0f,
                         static_cast<float>(std::round(uniform(rng, -8, 8) * 100) / 100)};
  Layout best;
  for (int attempt = 0; attempt < 30; ++attempt) {
    const RoomShape shape = synth::random_shape(rt, rng);
    Furnisher f(rt, shape, rng);
    bool ok;
    if (rt.name == "bedroom") {
      ok = furnish_bedroom(f);
    } else if (rt.name == "livingroom" || rt.name == "diningroom") {
      ok = furnish_living(f, rt.name == "diningroom");
    } else {
      ok = furnish_library(f);
    }
    if (!ok || f.count() < rt.min_objects) continue;
    Layout l = f.take_layout(rt, scene_id);
    l.floor = FloorPlan::from_points(shape.ring, centroid);
    if (!survives_triangles(l.floor)) continue;
    if (!main_furniture_present(rt.name, l)) continue;
    if (check_layout(l).ok()) return l;
    best = std::move(l);
  }
  return best;
}

std::vector<Layout> synth_rooms(const RoomType& rt, uint64_t seed, size_t n, int threads) {
  std::vector<Layout> rooms(n);
  int t =
      threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  t = static_cast<int>(std::min<size_t>(static_cast<size_t>(t), std::max<size_t>(n, 1)));
  if (t <= 1) {
    for (size_t i = 0; i < n; ++i) rooms[i] = synth_room(rt, seed, i);
    return rooms;
  }
  std::vector<std::thread> pool;
  for (int k = 0; k < t; ++k) {
    pool.emplace_back([&, k] {
      for (size_t i = static_cast<size_t>(k); i < n; i += static_cast<size_t>(t))
        rooms[i] = synth_room(rt, seed, i);
    });
  }
  for (auto& th : pool) th.join();
  return rooms;
}

}  // namespace cofs
