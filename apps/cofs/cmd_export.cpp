// `cofs export INPUT -o OUT.glb|.json|.npz`: converts one layout (scene JSON, ATISS room
// folder or boxes.npz) to a glTF binary (boxes on the floor mesh), a scene JSON, or an
// ATISS room folder (OUT must be <room_dir>/boxes.npz; room_mask.png is written beside).
// With --future DIR the .glb draws each object as the closest 3D-FUTURE model of its class.
#include <spdlog/spdlog.h>

#include <memory>
#include <string>

#include "command.h"
#include "core/error.h"
#include "data/atiss_room.h"
#include "export/gltf.h"
#include "furniture_cli.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"
#include "layout_input.h"

namespace {

namespace fs = std::filesystem;

struct ExportArgs {
  std::string input, output, room_type;
  float room_side = 0.0f;
  cofs::cli::FurnitureArgs furniture;
};

cofs::cli::Runner setup_export(CLI::App& app) {
  auto a = std::make_shared<ExportArgs>();
  app.add_option("input", a->input, "scene JSON, ATISS room folder, or boxes.npz")->required();
  app.add_option("-o,--output", a->output,
                 "output: .glb, .json (scene JSON) or <room_dir>/boxes.npz")
      ->required();
  app.add_option("--room-type", a->room_type,
                 "class list for an ATISS room without dataset_stats.txt beside it");
  app.add_option("--room-side", a->room_side,
                 "room_layout window of a written boxes.npz (default: the room type's)");
  cofs::cli::add_furniture_options(app, a->furniture);
  return [a]() {
    const fs::path out = a->output;
    const std::string ext = cofs::cli::lower_extension(out);
    if (ext != ".glb" && ext != ".json" && ext != ".npz") {
      throw cofs::InputError(a->output + ": unknown output type '" + ext +
                             "' (use .glb, .json or .npz)");
    }
    if (ext == ".npz" && out.filename() != "boxes.npz") {
      throw cofs::InputError(a->output +
                             ": an ATISS room is written as <room_dir>/boxes.npz; name the file "
                             "boxes.npz");
    }
    if (!a->furniture.future.empty() && ext != ".glb") {
      throw cofs::InputError("--future: 3D-FUTURE models go into a .glb output, not " + a->output);
    }
    const auto furniture = cofs::cli::open_furniture(a->furniture);
    const cofs::cli::LayoutInput in = cofs::cli::read_layout_input(a->input, a->room_type);
    if (ext == ".glb") {
      cofs::GlbSummary summary;
      const cofs::GlbOptions opts = cofs::cli::glb_options(a->furniture, furniture.get());
      cofs::write_glb(in.layout, out, opts, &summary);
      if (furniture) cofs::cli::log_furniture_summary(summary);
    } else if (ext == ".json") {
      cofs::write_scene_json(out, in.layout);
    } else {
      float side = a->room_side;
      if (side == 0.0f) side = cofs::room_type(in.layout.room_type).room_side;
      if (!(side > 0.0f))
        throw cofs::InputError("--room-side must be > 0, got " + std::to_string(side));
      cofs::AtissRoomInfo info = in.info;
      if (!in.atiss) {
        info.scene_id = in.layout.scene_id;
        info.scene_type = in.layout.room_type;
      }
      const fs::path room_dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
      cofs::write_atiss_room(room_dir, in.layout, in.class_labels, side, info);
    }
    spdlog::info("wrote {} ({} objects, {})", a->output, in.layout.objects.size(),
                 in.layout.room_type);
    return 0;
  };
}

COFS_COMMAND("export", "Convert a layout to glTF (.glb), scene JSON or an ATISS boxes.npz",
             setup_export);

}  // namespace
