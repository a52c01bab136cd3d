// `cofs import-3dfront`: raw 3D-FRONT house JSONs + 3D-FUTURE models -> an ATISS-format
// dataset folder of one room type (src/data/front_import.h does the work).
#include <spdlog/spdlog.h>

#include <array>
#include <memory>

#include "command.h"
#include "core/error.h"
#include "data/front_import.h"

namespace {

cofs::cli::Runner setup_import(CLI::App& app) {
  auto a = std::make_shared<cofs::FrontImportOptions>();
  auto paths = std::make_shared<std::array<std::string, 7>>();
  app.add_option("--front", (*paths)[0], "3D-FRONT folder of house *.json files")->required();
  app.add_option("--future", (*paths)[1],
                 "3D-FUTURE-model folder (<model id>/raw_model.obj, model_info.json)")
      ->required();
  app.add_option("--model-info", (*paths)[2],
                 "3D-FUTURE model_info.json (default: <future>/model_info.json)");
  app.add_option("--room-type", a->room_type, "bedroom, livingroom, diningroom or library")
      ->capture_default_str();
  app.add_option("--out", (*paths)[3],
                 "output dataset folder (created; an existing one is resumed)")
      ->required();
  app.add_option("--splits", (*paths)[4],
                 "ATISS split CSV (instanceid,split); rooms it does not list are dropped "
                 "(default: keep all, split 80/10/10 by a hash of the instance id)");
  app.add_option("--invalid-rooms", (*paths)[5],
                 "instance ids to drop, one a line (ATISS invalid_threed_front_rooms.txt)");
  app.add_option("--blacklist", (*paths)[6],
                 "model ids whose rooms are dropped, one a line (ATISS black_list.txt)");
  app.add_flag("--without-lamps", a->without_lamps,
               "remove ceiling and pendant lamps from the rooms");
  app.add_option("--jobs", a->jobs, "worker threads (0 = all cores)")->capture_default_str();
  return [a, paths]() {
    a->front_dir = (*paths)[0];
    a->future_dir = (*paths)[1];
    a->model_info = (*paths)[2];
    a->out = (*paths)[3];
    a->splits = (*paths)[4];
    a->invalid_rooms = (*paths)[5];
    a->blacklist = (*paths)[6];
    if (a->jobs < 0) throw cofs::InputError("--jobs must be >= 0, got " + std::to_string(a->jobs));
    if (a->jobs == 0) a->jobs = cofs::cli::global_options().threads;
    const cofs::FrontImportSummary s = cofs::import_3dfront(*a);
    spdlog::info(
        "{} houses ({} malformed), {} rooms seen; {} {} rooms written, {} kept from an earlier run",
        s.houses, s.houses_failed, s.rooms_seen, s.rooms_written, a->room_type, s.rooms_kept);
    for (const auto& [split, n] : s.rooms_per_split) spdlog::info("  {}: {} rooms", split, n);
    for (const auto& [reason, n] : s.dropped) spdlog::info("  dropped {}: {}", reason, n);
    spdlog::info("models: {} read, {} from the cache; details in {}", s.models_read,
                 s.models_cached, (a->out / "import_summary.json").string());
    return 0;
  };
}

COFS_COMMAND("import-3dfront",
             "Import raw 3D-FRONT + 3D-FUTURE into an ATISS-format dataset (no Python)",
             setup_import);

}  // namespace
