// Renderer: image size, colours at known pixels (class colour at a box centre, floor,
// background), the ATISS orientation, lamps drawn translucent on top, the evaluation
// ("fid") style, PNG written atomically and decoding back to the same pixels, SVG, the
// class colour table, and errors. Also renders examples/bedroom_scene.json into the
// build folder (render_example_*.png) for a person to look at.
#include <gtest/gtest.h>

#include <cairo.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include "core/error.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"
#include "render/render.h"

// cairo 1.16's toy text API keeps a few fontconfig patterns for the life of the process
// (1 KB, the same after 1 or 100 renders); LeakSanitizer would report them at exit.
extern "C" const char* __lsan_default_suppressions() {
  return "leak:libfontconfig.so\n";
}

namespace cofs {
namespace {

namespace fs = std::filesystem;

using Rgb = std::array<uint8_t, 3>;

Layout small_layout() {
  Layout l;
  l.room_type = "bedroom";
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  l.objects.push_back({"double_bed", {1.0f, 0.4f, 1.0f}, {0.5f, 0.4f, 0.6f}, 0.0f});
  l.objects.push_back({"wardrobe", {-1.0f, 1.0f, -1.0f}, {0.6f, 1.0f, 0.3f}, 0.0f});
  return l;
}

// Pixel of world point (x, z) for a size-n render with half window `side`.
Rgb pixel_at(const Image& img, double x, double z, double side) {
  const int n = img.height;
  const int c = static_cast<int>((x + side) / (2 * side) * n);
  const int r = static_cast<int>((z + side) / (2 * side) * n);
  const size_t i =
      (static_cast<size_t>(r) * static_cast<size_t>(img.width) + static_cast<size_t>(c)) * 3;
  return {img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]};
}

Rgb pixel(const Image& img, int c, int r) {
  const size_t i =
      (static_cast<size_t>(r) * static_cast<size_t>(img.width) + static_cast<size_t>(c)) * 3;
  return {img.rgb[i], img.rgb[i + 1], img.rgb[i + 2]};
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::path(COFS_BINARY_DIR) / "test-tmp" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(Render, SizeAndColoursAtKnownPixels) {
  RenderOptions o;
  o.size = 256;
  const Image img = render_image(small_layout(), o);
  ASSERT_EQ(img.width, 256);
  ASSERT_EQ(img.height, 256);
  ASSERT_EQ(img.rgb.size(), 256u * 256u * 3u);
  const double side = room_type("bedroom").room_side;
  EXPECT_EQ(pixel_at(img, 1.0, 1.0, side), class_color("double_bed"));
  EXPECT_EQ(pixel_at(img, -1.0, -1.0, side), class_color("wardrobe"));
  EXPECT_EQ(pixel(img, 3, 3), (Rgb{247, 247, 245}));                // background
  EXPECT_EQ(pixel_at(img, -1.3, 1.3, side), (Rgb{234, 227, 214}));  // floor
}

TEST(Render, OrientationMatchesTheFloorMask) {
  // The bed is at +x, +z: right columns, bottom rows; the wardrobe at -x, -z.
  RenderOptions o = fid_render_options();
  Layout l = small_layout();
  const Image img = render_image(l, o);
  const Rgb bed = class_color("double_bed");
  long right_bottom = 0, elsewhere = 0;
  for (int r = 0; r < img.height; ++r) {
    for (int c = 0; c < img.width; ++c) {
      if (pixel(img, c, r) != bed) continue;
      (c > img.width / 2 && r > img.height / 2 ? right_bottom : elsewhere) += 1;
    }
  }
  EXPECT_GT(right_bottom, 100);
  EXPECT_EQ(elsewhere, 0);
}

TEST(Render, FidStyle) {
  const RenderOptions o = fid_render_options();
  EXPECT_EQ(o.size, 256);
  EXPECT_TRUE(o.fid_style);
  Layout l = small_layout();
  const Image img = render_image(l, o);
  ASSERT_EQ(img.width, 256);
  const double side = 3.1;
  EXPECT_EQ(pixel(img, 2, 2), (Rgb{0, 0, 0}));
  EXPECT_EQ(pixel(img, 2, 253), (Rgb{0, 0, 0}));  // no scale bar
  EXPECT_EQ(pixel_at(img, -1.3, 1.3, side), (Rgb{255, 255, 255}));
  EXPECT_EQ(pixel_at(img, 1.0, 1.0, side), class_color("double_bed"));
  // No marks: the whole bed interior is one colour.
  EXPECT_EQ(pixel_at(img, 1.0, 1.5, side), class_color("double_bed"));
}

TEST(Render, CeilingLampIsTranslucentAndDrawnLast) {
  Layout l = small_layout();
  // A lamp listed first, over the bed: it must not hide it.
  l.objects.insert(l.objects.begin(),
                   Object{"ceiling_lamp", {1.0f, 2.6f, 1.0f}, {0.3f, 0.1f, 0.3f}, 0.0f});
  RenderOptions o;
  o.size = 256;
  const Image img = render_image(l, o);
  const Rgb got = pixel_at(img, 1.1, 0.9, 3.1);
  const Rgb bed = class_color("double_bed"), lamp = class_color("ceiling_lamp");
  EXPECT_NE(got, bed);
  EXPECT_NE(got, lamp);
  // Closer to the bed than to the lamp colour.
  auto dist = [](Rgb a, Rgb b) {
    return std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]);
  };
  EXPECT_LT(dist(got, bed), dist(got, lamp));
}

TEST(Render, TallerObjectIsOnTop) {
  Layout l;
  l.room_type = "bedroom";
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  // The wardrobe (taller) first, a nightstand overlapping it second.
  l.objects.push_back({"wardrobe", {0.0f, 1.0f, 0.0f}, {0.6f, 1.0f, 0.3f}, 0.0f});
  l.objects.push_back({"nightstand", {0.0f, 0.25f, 0.0f}, {0.2f, 0.25f, 0.2f}, 0.0f});
  const Image img = render_image(l, fid_render_options());
  EXPECT_EQ(pixel_at(img, 0.0, 0.0, 3.1), class_color("wardrobe"));
}

TEST(Render, LegendWidensAndLabelsChangePixels) {
  RenderOptions o;
  o.size = 256;
  const Image plain = render_image(small_layout(), o);
  o.labels = true;
  const Image labelled = render_image(small_layout(), o);
  ASSERT_EQ(labelled.rgb.size(), plain.rgb.size());
  EXPECT_NE(labelled.rgb, plain.rgb);
  o.legend = true;
  const Image legend = render_image(small_layout(), o);
  EXPECT_EQ(legend.height, 256);
  EXPECT_GT(legend.width, 256);
  EXPECT_EQ(pixel(legend, legend.width - 2, legend.height - 2), (Rgb{255, 255, 255}));
}

TEST(Render, PngIsWrittenAndDecodesToTheSamePixels) {
  const fs::path dir = temp_dir("render_png");
  RenderOptions o;
  o.size = 200;
  o.labels = true;
  const Layout l = small_layout();
  render_png(l, dir / "a.png", o);
  const Image img = render_image(l, o);
  cairo_surface_t* s = cairo_image_surface_create_from_png((dir / "a.png").c_str());
  ASSERT_EQ(cairo_surface_status(s), CAIRO_STATUS_SUCCESS);
  ASSERT_EQ(cairo_image_surface_get_width(s), 200);
  ASSERT_EQ(cairo_image_surface_get_height(s), 200);
  const unsigned char* data = cairo_image_surface_get_data(s);
  const int stride = cairo_image_surface_get_stride(s);
  int mismatches = 0;
  for (int r = 0; r < 200; ++r) {
    for (int c = 0; c < 200; ++c) {
      uint32_t p;
      std::memcpy(&p, data + r * stride + c * 4, 4);
      const Rgb want = pixel(img, c, r);
      mismatches +=
          (((p >> 16) & 255) != want[0]) || (((p >> 8) & 255) != want[1]) || ((p & 255) != want[2]);
    }
  }
  cairo_surface_destroy(s);
  EXPECT_EQ(mismatches, 0);
  // Only the file itself: no temporary left beside it.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 1);
}

TEST(Render, SvgIsWellFormed) {
  const fs::path dir = temp_dir("render_svg");
  RenderOptions o;
  o.labels = true;
  o.legend = true;
  render_svg(small_layout(), dir / "a.svg", o);
  std::ifstream in(dir / "a.svg");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(text.size(), 500u);
  EXPECT_EQ(text.rfind("<?xml", 0), 0u);
  EXPECT_NE(text.find("<svg"), std::string::npos);
  EXPECT_NE(text.find("</svg>"), std::string::npos);
}

TEST(Render, FailedWritesLeaveNothingBehind) {
  const fs::path dir = temp_dir("render_fail");
  std::ofstream(dir / "file.txt") << "x";
  // The parent "folder" is a file: the write fails and no temporary stays.
  EXPECT_ANY_THROW(render_png(small_layout(), dir / "file.txt" / "a.png", RenderOptions{}));
  EXPECT_ANY_THROW(render_svg(small_layout(), dir / "file.txt" / "a.svg", RenderOptions{}));
  // A layout that cannot be rendered: InputError before any file is created.
  Layout bad = small_layout();
  bad.objects[0].half_size.x = std::nanf("");
  EXPECT_THROW(render_png(bad, dir / "b.png", RenderOptions{}), InputError);
  EXPECT_THROW(render_svg(bad, dir / "b.svg", RenderOptions{}), InputError);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 1);
}

TEST(Render, Errors) {
  Layout l = small_layout();
  l.room_type = "kitchen";
  EXPECT_THROW(render_image(l, RenderOptions{}), InputError);
  RenderOptions o;
  o.room_side = 3.0f;
  EXPECT_NO_THROW(render_image(l, o));
  o.size = 4;
  EXPECT_THROW(render_image(l, o), InputError);
  o.size = 256;
  o.room_side = -1.0f;
  EXPECT_THROW(render_image(l, o), InputError);
  EXPECT_THROW(write_png(Image{}, "x.png"), std::invalid_argument);
}

TEST(ClassColor, TableCoversEveryClassOfEveryRoomTypeWithDistinctColours) {
  std::set<Rgb> colours;
  std::set<std::string> names;
  for (const auto& [name, c] : class_color_table()) {
    EXPECT_TRUE(names.insert(name).second) << name;
    EXPECT_TRUE(colours.insert(c).second) << name;
    EXPECT_NE(c, kUnknownClassColor);
    EXPECT_NE(c, (Rgb{255, 255, 255}));
    EXPECT_NE(c, (Rgb{0, 0, 0}));
  }
  for (const auto& rt : all_room_types()) {
    for (const auto& cls : rt.object_types) {
      EXPECT_TRUE(names.count(cls)) << rt.name << ": " << cls << " has no colour";
      EXPECT_NE(class_color(cls), kUnknownClassColor) << cls;
    }
  }
  EXPECT_EQ(class_color("no_such_class"), kUnknownClassColor);
}

TEST(Render, ExampleBedroom) {
  const Layout l = read_scene_json(fs::path(COFS_SOURCE_DIR) / "examples" / "bedroom_scene.json");
  RenderOptions o;
  o.labels = true;
  o.legend = true;
  const fs::path out = fs::path(COFS_BINARY_DIR) / "render_example_bedroom.png";
  render_png(l, out, o);
  render_png(l, fs::path(COFS_BINARY_DIR) / "render_example_bedroom_fid.png", fid_render_options());
  render_svg(l, fs::path(COFS_BINARY_DIR) / "render_example_bedroom.svg", o);
  EXPECT_GT(fs::file_size(out), 1000u);
}

}  // namespace
}  // namespace cofs

namespace cofs {
namespace {

TEST(Render, ExtremeButValidValuesDoNotBreakCairo) {
  // The largest values the scene JSON reader accepts: far outside the window.
  Layout l = small_layout();
  l.objects.push_back({"wardrobe", {1e5f, 0.5f, -1e5f}, {1e3f, 1e3f, 1e3f}, 3.0f});
  l.objects.push_back({"ceiling_lamp", {-1e5f, 2.0f, 1e5f}, {1e3f, 0.1f, 1e-6f}, 0.0f});
  l.objects.push_back({"chair", {0.0f, 0.5f, 0.0f}, {1e-6f, 1e-6f, 1e-6f}, -3.0f});
  l.floor = FloorPlan::from_points({{-1e5, -1e5}, {1e5, -1e5}, {1e5, 1e5}, {-1e5, 1e5}});
  RenderOptions o;
  o.size = 128;
  o.labels = true;
  o.legend = true;
  const Image img = render_image(l, o);
  EXPECT_EQ(img.height, 128);
  EXPECT_FALSE(render_svg_string(l, o).empty());
  const Image fid = render_image(l, fid_render_options());
  EXPECT_EQ(pixel(fid, 5, 5), (Rgb{255, 255, 255}));  // all floor
}

}  // namespace
}  // namespace cofs

namespace cofs {
namespace {

TEST(Render, FloorHolesStayEmpty) {
  Layout l = small_layout();
  l.floor.polygons[0].holes.push_back({{-0.5, 0.5}, {0.5, 0.5}, {0.5, -0.5}, {-0.5, -0.5}});
  const Image fid = render_image(l, fid_render_options());
  EXPECT_EQ(pixel_at(fid, 0.0, 0.0, 3.1), (Rgb{0, 0, 0}));
  EXPECT_EQ(pixel_at(fid, -1.5, 1.5, 3.1), (Rgb{255, 255, 255}));
  RenderOptions o;
  o.size = 256;
  const Image img = render_image(l, o);
  EXPECT_EQ(pixel_at(img, 0.0, 0.0, 3.1), (Rgb{247, 247, 245}));
}

}  // namespace
}  // namespace cofs
