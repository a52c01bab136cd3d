// The floor mask as ATISS renders it: white floor on black, orthographic top-down camera
// at (0, 4, 0) looking at the origin with up (0, 0, -1), window [-room_side, room_side]
// in x and z. Image column grows with +x, row grows with +z. Pixel (c, r) of a size-N
// mask covers x in [-side + c*2side/N, -side + (c+1)*2side/N], likewise z for rows.
#pragma once

#include <cstdint>
#include <vector>

#include "layout/layout.h"

namespace cofs {

// (size, size) bytes, row-major, 255 = floor, 0 = outside. antialias = false gives the
// binary mask (a pixel is floor when its centre is inside), as ATISS's renderer does.
std::vector<uint8_t> rasterize_floor_mask(const FloorPlan& floor, float room_side, int size = 256,
                                          bool antialias = false);

// Resizes a (in, in) uint8 mask to (out, out) floats in [0, 1] with a triangle (bilinear)
// filter whose support scales with the reduction, as PIL's BILINEAR resize does.
std::vector<float> resize_mask(const std::vector<uint8_t>& mask, int in, int out);

// The network input: rasterise at 256 then resize to `out` (64), values in [0, 1].
std::vector<float> floor_mask_input(const FloorPlan& floor, float room_side, int out = 64);

}  // namespace cofs
