// Top-down renders of a layout on its floor plan with cairo: PNG for people and for FID
// (the ATISS 256x256 window), and SVG. Same camera as the floor mask (floor_mask.h):
// image column grows with +x, row grows with +z, the window is +-room_side around the
// floor centroid. Each class has a fixed colour (class_color, documented in
// docs/render.md); each box gets a mark on its front side (local +z).
//
// Drawing order: floor, then floor objects by the height of their top (y + half_y),
// lowest first, as a camera above sees them; ceiling objects (ceiling_lamp,
// pendant_lamp) last as translucent circles so that they never hide furniture; then
// labels, the scale bar and the legend.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <utility>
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

// Image sizes a render accepts (pixels per side; render_* reject others). 8192^2 RGBA
// is 256 MiB.
constexpr int kMinRenderSize = 16, kMaxRenderSize = 8192;
// Throws InputError("<option> must be in [16, 8192], got N") for other sizes: for a
// command to reject a size option before any work, rather than at its first render.
void check_render_size(int size, const std::string& option);

// RGB bytes (size, size[+legend], 3) row-major.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
};
// Throws InputError for an invalid layout (validate_layout), an unknown room type when
// opts.room_side is 0, or a size outside [16, 8192].
Image render_image(const Layout& layout, const RenderOptions& opts);
void write_png(const Image& img, const std::filesystem::path& path);  // atomic
void render_png(const Layout& layout, const std::filesystem::path& path, const RenderOptions& opts);
void render_svg(const Layout& layout, const std::filesystem::path& path, const RenderOptions& opts);
// The SVG document as text (what render_svg writes).
std::string render_svg_string(const Layout& layout, const RenderOptions& opts);

// Fixed, documented colour of a class (sRGB 0..255); unknown labels get grey.
std::array<uint8_t, 3> class_color(const std::string& label);
// The colour of unknown labels.
constexpr std::array<uint8_t, 3> kUnknownClassColor = {150, 150, 150};
// The whole table (class name -> colour), in a fixed order: every class of every
// built-in room type appears once.
const std::vector<std::pair<std::string, std::array<uint8_t, 3>>>& class_color_table();

}  // namespace cofs
