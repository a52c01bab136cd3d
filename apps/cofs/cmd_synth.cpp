// `cofs synth`: writes the built-in synthetic dataset of one room type (procedural floor
// plans furnished by interior-design rules, src/synth/synth.h) as an ATISS-format
// dataset folder (src/data/dataset.h).
#include <spdlog/spdlog.h>

#include <memory>

#include "command.h"
#include "core/error.h"
#include "data/dataset.h"
#include "layout/room_type.h"
#include "synth/rules.h"
#include "synth/synth.h"

namespace {

struct SynthArgs {
  std::string room_type, out;
  int64_t rooms = 1000;
  int64_t seed = 1;
  bool overwrite = false;
  double train = 0.8, val = 0.1;
};

cofs::cli::Runner setup_synth(CLI::App& app) {
  auto a = std::make_shared<SynthArgs>();
  app.add_option("--room-type", a->room_type, "bedroom, livingroom, diningroom or library")
      ->required();
  app.add_option("--rooms", a->rooms, "number of rooms")->capture_default_str();
  app.add_option("--seed", a->seed, "random seed (rooms and split)")
      ->check(cofs::cli::non_negative())
      ->capture_default_str();
  app.add_option("--out", a->out, "output dataset folder")->required();
  app.add_flag("--overwrite", a->overwrite, "replace an existing output folder");
  app.add_option("--train", a->train, "share of rooms in the train split")->capture_default_str();
  app.add_option("--val", a->val, "share of rooms in the val split (test = the rest)")
      ->capture_default_str();
  return [a]() {
    const cofs::RoomType& rt = cofs::room_type(a->room_type);
    if (a->rooms < 1)
      throw cofs::InputError("--rooms must be >= 1, got " + std::to_string(a->rooms));
    if (a->seed < 0) throw cofs::InputError("--seed must be >= 0, got " + std::to_string(a->seed));
    if (!(a->train >= 0 && a->val >= 0 && a->train + a->val <= 1.0 + 1e-9)) {
      throw cofs::InputError("--train and --val must be >= 0 with train + val <= 1, got " +
                             std::to_string(a->train) + " and " + std::to_string(a->val));
    }
    const int threads = cofs::cli::global_options().threads;
    const auto rooms = cofs::synth_rooms(rt, static_cast<uint64_t>(a->seed),
                                         static_cast<size_t>(a->rooms), threads);
    size_t objects = 0, passing = 0;
    for (const auto& l : rooms) {
      objects += l.objects.size();
      passing += cofs::check_layout(l).ok();
    }
    spdlog::info("synthesised {} {} rooms: {:.2f} objects per room, {:.1f}% pass every rule",
                 rooms.size(), rt.name,
                 static_cast<double>(objects) / static_cast<double>(rooms.size()),
                 100.0 * static_cast<double>(passing) / static_cast<double>(rooms.size()));
    cofs::SplitFractions fr;
    fr.train = a->train;
    fr.val = a->val;
    cofs::write_dataset(a->out, rooms, rt.name, fr, static_cast<uint64_t>(a->seed), a->overwrite);
    spdlog::info("wrote {}", a->out);
    return 0;
  };
}

COFS_COMMAND("synth", "Write the built-in synthetic dataset of a room type (ATISS format)",
             setup_synth);

}  // namespace
