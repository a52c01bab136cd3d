// The built-in synthetic dataset: procedural floor plans (rectangles, L-shapes, notched
// rooms within the room type's extent) furnished by interior-design rules, per room type
// and with the ATISS classes. Deterministic per (room type, seed, index).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "layout/layout.h"
#include "layout/room_type.h"

namespace cofs {

// Room `index` of the stream seeded by `seed`: the same triple gives the same room.
// scene_id is "<RoomTypeName>-<index>" (e.g. "Bedroom-42").
Layout synth_room(const RoomType& rt, uint64_t seed, uint64_t index);

// Rooms [0, n) (in parallel over `threads`, same result for any thread count).
std::vector<Layout> synth_rooms(const RoomType& rt, uint64_t seed, size_t n, int threads = 1);

}  // namespace cofs
