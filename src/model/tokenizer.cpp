#include "model/tokenizer.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "layout/geometry.h"
#include "render/floor_mask.h"

namespace cofs {

int Tokenizer::class_id(const std::string& label) const {
  const auto it = std::find(object_types.begin(), object_types.end(), label);
  if (it == object_types.end()) throw InputError("unknown class '" + label + "' for this model");
  return static_cast<int>(it - object_types.begin());
}

std::vector<float> Tokenizer::encode_floor(const FloorPlan& floor) const {
  return floor_mask_input(floor, room_side, mask_size);
}

RoomTokens Tokenizer::encode(const Layout& room, double rotation,
                             const std::vector<int>& order) const {
  RoomTokens t;
  const size_t k = order.empty() ? room.objects.size() : order.size();
  t.cls.resize(k);
  t.val.resize(k * kNumAttrs);
  for (size_t j = 0; j < k; ++j) {
    const Object& o = room.objects[order.empty() ? j : static_cast<size_t>(order[j])];
    AttrValues v = attr_values(o);
    if (rotation != 0.0) {
      const Vec2 p = rotate_yaw({v[kTx], v[kTz]}, rotation);
      v[kTx] = static_cast<float>(p.x);
      v[kTz] = static_cast<float>(p.z);
      v[kYaw] = wrap_angle(static_cast<float>(v[kYaw] + rotation));
    }
    t.cls[j] = class_id(o.label);
    for (int a = 0; a < kNumAttrs; ++a)
      t.val[j * kNumAttrs + static_cast<size_t>(a)] =
          bounds.normalize(a, v[static_cast<size_t>(a)]);
  }
  t.floor = encode_floor(rotation != 0.0 ? room.floor.rotated(rotation) : room.floor);
  return t;
}

Object Tokenizer::decode_object(int64_t cls, const float* val) const {
  if (cls < 0 || cls >= static_cast<int64_t>(object_types.size())) {
    throw InputError("class id " + std::to_string(cls) + " outside the model's " +
                     std::to_string(object_types.size()) + " classes");
  }
  AttrValues v{};
  for (int a = 0; a < kNumAttrs; ++a) v[static_cast<size_t>(a)] = bounds.denormalize(a, val[a]);
  Object o;
  o.label = object_types[static_cast<size_t>(cls)];
  set_attr_values(o, v);
  o.yaw = wrap_angle(o.yaw);
  return o;
}

std::vector<double> Tokenizer::occupancy_frame() const {
  std::vector<double> f;
  for (int a : {kTx, kTz, kSx, kSz, kYaw}) {
    const double lo = bounds.lo[static_cast<size_t>(a)], hi = bounds.hi[static_cast<size_t>(a)];
    f.push_back(lo);
    f.push_back(hi > lo ? hi : lo + 1e-6);  // degenerate: every value denormalises to lo
  }
  f.push_back(room_side);
  return f;
}

AttrBounds rotation_safe_bounds(const AttrBounds& b, bool quarter_turns_only) {
  AttrBounds r = b;
  const double mx = std::max(std::abs(b.lo[kTx]), std::abs(b.hi[kTx]));
  const double mz = std::max(std::abs(b.lo[kTz]), std::abs(b.hi[kTz]));
  const float radius =
      static_cast<float>(quarter_turns_only ? std::max(mx, mz) : std::sqrt(mx * mx + mz * mz));
  r.lo[kTx] = r.lo[kTz] = -radius;
  r.hi[kTx] = r.hi[kTz] = radius;
  r.lo[kYaw] = static_cast<float>(-M_PI);
  r.hi[kYaw] = static_cast<float>(M_PI);
  return r;
}

}  // namespace cofs
