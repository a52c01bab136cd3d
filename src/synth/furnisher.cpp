// The placement engine of the synthetic furnishing rules (see furnisher.h).
#include "synth/furnisher.h"

#include <algorithm>
#include <cmath>

namespace cofs::synth {

namespace {

// Overlaps smaller than this (m^2) are numerical contact, not collision.
constexpr double kContact = 1e-6;

bool hits(const Footprint& a, const Footprint& b) {
  return overlap_area(a, b) > kContact;
}

}  // namespace

Furnisher::Furnisher(const RoomType& rt, const RoomShape& shape, std::mt19937_64& rng)
    : shape_(shape), rng_(rng), max_objects_(rt.max_objects) {
  ceiling_ = std::round(uniform(rng_, 2.6, 2.95) * 100.0) / 100.0;
}

bool Furnisher::has(const std::string& label) const {
  return std::any_of(placed_.begin(), placed_.end(),
                     [&](const Placed& p) { return p.obj.label == label; });
}

Object Furnisher::make(const std::string& label, Vec3 half, Vec2 c, double yaw) {
  Object o;
  o.label = label;
  o.half_size = half;
  o.position = {static_cast<float>(c.x), half.y, static_cast<float>(c.z)};
  o.yaw = wrap_angle(static_cast<float>(yaw));
  return o;
}

Footprint Furnisher::front_zone(const Object& o, double depth) {
  const Vec2 f = front_direction(o.yaw);
  const double d = o.half_size.z + 0.5 * depth;
  return footprint({o.position.x + f.x * d, o.position.z + f.z * d}, o.half_size.x, 0.5 * depth,
                   o.yaw);
}

bool Furnisher::fits(const Candidate& c, int group) const {
  const Footprint fp = footprint(c.obj);
  if (!shape_.contains(fp)) return false;
  if (is_ceiling_object(c.obj.label)) return true;
  for (const Placed& p : placed_) {
    if (p.ceiling) continue;
    if (hits(fp, p.fp)) return false;
    if (p.group == group) continue;
    for (const Footprint& z : p.zones) {
      if (hits(fp, z)) return false;
    }
    for (const Footprint& z : c.zones) {
      if (hits(z, p.fp)) return false;
    }
  }
  return true;
}

bool Furnisher::try_add(const std::vector<Candidate>& members, int group) {
  if (static_cast<int>(members.size()) > slots_left()) return false;
  const size_t before = placed_.size();
  for (const Candidate& c : members) {
    if (!fits(c, group)) {
      placed_.resize(before);
      return false;
    }
    Placed p;
    p.obj = c.obj;
    p.fp = footprint(c.obj);
    p.ceiling = is_ceiling_object(c.obj.label);
    p.group = group;
    p.zones = c.zones;
    placed_.push_back(std::move(p));
  }
  return true;
}

int Furnisher::place_on_wall(const std::string& label, Vec3 half, double clear, double corner,
                             int tries) {
  const auto& walls = shape_.walls;
  std::vector<double> weights(walls.size());
  for (size_t i = 0; i < walls.size(); ++i)
    weights[i] = std::max(0.0, walls[i].length - 2.0 * half.x - 0.02);
  const int group = new_group();
  for (int k = 0; k < tries; ++k) {
    const Wall& w = walls[pick_weighted(rng_, weights)];
    const double room = w.length - 2.0 * half.x;
    if (room < 0.02) continue;
    double t;
    if (chance(rng_, corner)) {
      const double g = uniform(rng_, 0.0, 0.02);
      t = chance(rng_, 0.5) ? half.x + g : w.length - half.x - g;
    } else {
      t = half.x + 0.01 + u01(rng_) * (room - 0.02);
    }
    const Frame f = wall_frame(w, t);
    const double gap = uniform(rng_, 0.0, 0.03);
    Candidate c;
    c.obj = make(label, half, f.at(0, gap + half.z), f.yaw);
    if (clear > 0) c.zones.push_back(front_zone(c.obj, clear));
    // The clearance must be floor too (the object faces into the room).
    if (clear > 0 && !shape_.contains(c.zones.back())) continue;
    if (try_add(c, group)) return count() - 1;
  }
  return -1;
}

int Furnisher::place_lamp(const std::string& label, Vec2 c) {
  const Vec3 half = sample_half_size(label, rng_);
  Object o = make(label, half, c, 0.0);
  o.position.y = static_cast<float>(ceiling_ - half.y);
  // One lamp per spot: keep 1 m between lamp centres.
  for (const Placed& p : placed_) {
    if (p.ceiling && std::hypot(p.obj.position.x - c.x, p.obj.position.z - c.z) < 1.0) return -1;
  }
  if (!try_add(Candidate{o, {}}, new_group())) return -1;
  return count() - 1;
}

Layout Furnisher::take_layout(const RoomType& rt, const std::string& scene_id) {
  Layout l;
  l.room_type = rt.name;
  l.scene_id = scene_id;
  // Random object order (as in a house JSON), by our own Fisher-Yates so that every
  // standard library gives the same order.
  std::vector<Placed> items = std::move(placed_);
  placed_.clear();
  for (size_t i = items.size(); i > 1; --i) {
    const size_t j = static_cast<size_t>(u01(rng_) * static_cast<double>(i));
    std::swap(items[i - 1], items[std::min(j, i - 1)]);
  }
  for (auto& p : items) l.objects.push_back(std::move(p.obj));
  return l;
}

}  // namespace cofs::synth
