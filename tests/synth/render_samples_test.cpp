// Renders sample synthetic rooms for a person to look at, when COFS_SYNTH_RENDER_DIR
// names a folder (skipped otherwise): <dir>/<roomtype>_<index>.png with labels.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "render/render.h"
#include "synth/synth.h"

namespace cofs {
namespace {

TEST(SynthRender, SampleRooms) {
  const char* dir = std::getenv("COFS_SYNTH_RENDER_DIR");
  if (!dir) GTEST_SKIP() << "set COFS_SYNTH_RENDER_DIR to render sample rooms";
  const char* n_env = std::getenv("COFS_SYNTH_RENDER_N");
  const int n = n_env ? std::atoi(n_env) : 6;
  const char* seed_env = std::getenv("COFS_SYNTH_RENDER_SEED");
  const uint64_t seed = seed_env ? std::strtoull(seed_env, nullptr, 10) : 1;
  std::filesystem::create_directories(dir);
  RenderOptions opts;
  opts.size = 512;
  opts.labels = true;
  for (const RoomType& rt : all_room_types()) {
    for (int i = 0; i < n; ++i) {
      const Layout l = synth_room(rt, seed, static_cast<uint64_t>(i));
      render_png(l, std::filesystem::path(dir) / (rt.name + "_" + std::to_string(i) + ".png"), opts);
    }
  }
}

}  // namespace
}  // namespace cofs
