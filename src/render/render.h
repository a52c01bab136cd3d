// Top-down renders of a layout on its floor plan with cairo: PNG for people and for FID
// (the ATISS 256x256 window), and SVG. Same camera as the floor mask (floor_mask.h).
// Each class has a fixed colour (class_color); each box gets a mark on its front side.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "layout/layout.h"

namespace cofs {

struct RenderOptions {
  int size = 768;           // image width = height, pixels
  float room_side = 0.0f;   // half window, metres; 0 = the room type's room_side
  bool labels = false;      // class name on each box
  bool legend = false;      // class colour legend (extends the image to the right)
  bool front_marks = true;  // a mark on each box's front side
  bool fid_style = false;   // ATISS-like evaluation render: 256 px, black background,
                            // white floor, filled class-coloured boxes, no marks/labels
};

// The options of the evaluation renders (FID/KID/CAS): 256x256 in the ATISS window.
RenderOptions fid_render_options();

// RGB bytes (size, size[+legend], 3) row-major.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
};
Image render_image(const Layout& layout, const RenderOptions& opts);
void write_png(const Image& img, const std::filesystem::path& path);  // atomic
void render_png(const Layout& layout, const std::filesystem::path& path, const RenderOptions& opts);
void render_svg(const Layout& layout, const std::filesystem::path& path, const RenderOptions& opts);

// Fixed, documented colour of a class (sRGB 0..255); unknown labels get grey.
std::array<uint8_t, 3> class_color(const std::string& label);

}  // namespace cofs
