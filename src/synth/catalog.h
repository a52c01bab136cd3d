// Private to src/synth: realistic size ranges of each furniture class (half extents in
// metres, local x = width, y = height, z = depth; the front is local +z), drawn per room.
#pragma once

#include <random>
#include <string_view>

#include "layout/layout.h"

namespace cofs::synth {

// Variants of a class whose size depends on its use.
enum class SizeVariant {
  kDefault,
  kLiving,  // the bigger living-room pieces (tv_stand, cabinet, coffee_table)
  kBench,   // a stool used as a bench at the foot of a bed
  kRound,   // a round piece: half x == half z (a round coffee or tea table is smaller)
  kOffice,  // a lounge_chair used as an office chair at a desk
};

// Half extents of a random instance of `label`. Unknown labels get a 0.3 m cube.
Vec3 sample_half_size(std::string_view label, std::mt19937_64& rng,
                      SizeVariant v = SizeVariant::kDefault);

}  // namespace cofs::synth
