// The floor mask as ATISS renders it: white floor on black, orthographic top-down camera
// at (0, 4, 0) looking at the origin with up (0, 0, -1), window [-room_side, room_side]
// in x and z. Image column grows with +x, row grows with +z. Pixel (c, r) of a size-N
// mask covers x in [-side + c*2side/N, -side + (c+1)*2side/N], likewise z for rows.
//
// How that camera maps to pixels (checked against the sources, see floor_mask.cpp):
//   - ATISS scripts/utils.py scene_from_args: camera (0,4,0) -> (0,0,0), up (0,0,-1),
//     Matrix44.orthogonal_projection(left=-s, right=s, bottom=s, top=-s, near=0.1, far=6).
//     floor_plan_renderable subtracts floor_plan_centroid: the floor is centred.
//   - pyrr's look_at gives view x = world x, view y = -world z.
//   - pyrr's Matrix44.orthogonal_projection(left, right, top, bottom, ...) passes its
//     arguments positionally to create_orthogonal_projection(left, right, bottom, top, ...):
//     ATISS's keywords bottom=s, top=-s arrive swapped, so NDC y = view y / s = -z / s.
//   - simple-3dviz >= 0.4.0 (June 2021, before ATISS) returns Scene.frame flipped
//     ([::-1]) so that row 0 is the top of the GL window (NDC y = +1, i.e. z = -s).
//   Net effect: row 0 is z = -side, the last row z = +side; column 0 is x = -side.
//   room_layout in boxes.npz and room_mask.png have this same orientation.
#pragma once

#include <cstdint>
#include <vector>

#include "layout/layout.h"

namespace cofs {

// (size, size) bytes, row-major, 255 = floor, 0 = outside. antialias = false gives the
// binary mask (a pixel is floor when its centre is inside), as ATISS's renderer does.
// Pixel centres exactly on an edge follow the top-left rule (like OpenGL): inside on a
// left or top edge, outside on a right or bottom edge.
std::vector<uint8_t> rasterize_floor_mask(const FloorPlan& floor, float room_side, int size = 256,
                                          bool antialias = false);

// Resizes a (in, in) uint8 mask to (out, out) floats in [0, 1] with a triangle (bilinear)
// filter whose support scales with the reduction, as PIL's BILINEAR resize does.
// Bit-exact with ATISS's Image.fromarray(m).resize((out, out), Image.BILINEAR) / 255
// (PIL's 8-bit fixed-point path: horizontal pass, uint8 rounding, vertical pass).
std::vector<float> resize_mask(const std::vector<uint8_t>& mask, int in, int out);

// The network input: rasterise at 256 then resize to `out` (64), values in [0, 1].
std::vector<float> floor_mask_input(const FloorPlan& floor, float room_side, int out = 64);

}  // namespace cofs
