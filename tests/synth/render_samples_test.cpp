// Renders sample synthetic rooms for a person to look at, when COFS_SYNTH_RENDER_DIR
// names a folder (skipped otherwise): <dir>/<roomtype>_<index>.png with labels, and
// <dir>/<roomtype>_grid.png with the first 9 rooms side by side (3 x 3).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "render/render.h"
#include "synth/synth.h"

namespace cofs {
namespace {

TEST(SynthRender, SampleRooms) {
  // COFS_SYNTH_RENDER_DIR keeps the renders (e.g. for docs/); by default 3 rooms per type
  // go to a temporary folder and the test checks that they were drawn.
  const char* dir_env = std::getenv("COFS_SYNTH_RENDER_DIR");
  const std::string tmp =
      (std::filesystem::temp_directory_path() / ("cofs_synth_render_" + std::to_string(::getpid())))
          .string();
  const char* dir = dir_env ? dir_env : tmp.c_str();
  const char* n_env = std::getenv("COFS_SYNTH_RENDER_N");
  const int n = n_env ? std::atoi(n_env) : (dir_env ? 6 : 3);
  const char* seed_env = std::getenv("COFS_SYNTH_RENDER_SEED");
  const uint64_t seed = seed_env ? std::strtoull(seed_env, nullptr, 10) : 1;
  std::filesystem::create_directories(dir);
  RenderOptions opts;
  opts.size = 512;
  opts.labels = true;
  for (const RoomType& rt : all_room_types()) {
    Image grid;
    const int cell = 400;
    grid.width = grid.height = 3 * cell;
    grid.rgb.assign(static_cast<size_t>(grid.width) * grid.height * 3, 255);
    for (int i = 0; i < n; ++i) {
      const Layout l = synth_room(rt, seed, static_cast<uint64_t>(i));
      render_png(l, std::filesystem::path(dir) / (rt.name + "_" + std::to_string(i) + ".png"),
                 opts);
      if (i >= 9) continue;
      RenderOptions small = opts;
      small.size = cell;
      const Image im = render_image(l, small);
      for (int y = 0; y < std::min(cell, im.height); ++y) {
        for (int x = 0; x < std::min(cell, im.width); ++x) {
          for (int c = 0; c < 3; ++c) {
            grid.rgb[(static_cast<size_t>((i / 3) * cell + y) * grid.width + (i % 3) * cell + x) *
                         3 +
                     c] = im.rgb[(static_cast<size_t>(y) * im.width + x) * 3 + c];
          }
        }
      }
    }
    write_png(grid, std::filesystem::path(dir) / (rt.name + "_grid.png"));
    for (int i = 0; i < n; ++i) {
      const auto png = std::filesystem::path(dir) / (rt.name + "_" + std::to_string(i) + ".png");
      ASSERT_TRUE(std::filesystem::exists(png)) << png;
      EXPECT_GT(std::filesystem::file_size(png), 1000u) << png;
    }
  }
  if (!dir_env) std::filesystem::remove_all(tmp);
}

}  // namespace
}  // namespace cofs
