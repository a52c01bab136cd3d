// `cofs render INPUT -o OUT.png|.svg`: a top-down picture of one layout (scene JSON,
// ATISS room folder or boxes.npz) on its floor plan, in the ATISS camera window.
// --fid-style gives the bare 256x256 evaluation render used for FID/KID/CAS.
#include <spdlog/spdlog.h>

#include <memory>
#include <string>

#include "command.h"
#include "core/error.h"
#include "layout_input.h"
#include "render/render.h"

namespace {

namespace fs = std::filesystem;

struct RenderArgs {
  std::string input, output, room_type;
  int size = 768;
  float room_side = 0.0f;
  bool labels = false, legend = false, fid_style = false, no_front_marks = false;
};

cofs::cli::Runner setup_render(CLI::App& app) {
  auto a = std::make_shared<RenderArgs>();
  app.add_option("input", a->input, "scene JSON, ATISS room folder, or boxes.npz")->required();
  app.add_option("-o,--output", a->output, "output image: .png or .svg")->required();
  CLI::Option* size = app.add_option("--size", a->size, "image width = height in pixels (16..8192)")
                          ->capture_default_str();
  app.add_flag("--labels", a->labels, "class name on each box");
  app.add_flag("--legend", a->legend, "class colour legend on the right");
  app.add_flag("--fid-style", a->fid_style,
               "evaluation render: 256 px, black background, white floor, filled class colours");
  app.add_flag("--no-front-marks", a->no_front_marks, "leave out the marks on the front sides");
  app.add_option("--room-side", a->room_side,
                 "half width of the window in metres (default: the room type's)");
  app.add_option("--room-type", a->room_type,
                 "class list for an ATISS room without dataset_stats.txt beside it");
  return [a, size]() {
    const std::string ext = cofs::cli::lower_extension(a->output);
    if (ext != ".png" && ext != ".svg") {
      throw cofs::InputError(a->output + ": unknown output type '" + ext + "' (use .png or .svg)");
    }
    const cofs::cli::LayoutInput in = cofs::cli::read_layout_input(a->input, a->room_type);
    cofs::RenderOptions o;
    if (a->fid_style) {
      o = cofs::fid_render_options();
      if (size->count() > 0) o.size = a->size;
    } else {
      o.size = a->size;
      o.labels = a->labels;
      o.legend = a->legend;
      o.front_marks = !a->no_front_marks;
    }
    o.room_side = a->room_side;
    if (ext == ".png") {
      cofs::render_png(in.layout, a->output, o);
    } else {
      cofs::render_svg(in.layout, a->output, o);
    }
    spdlog::info("wrote {} ({} objects, {})", a->output, in.layout.objects.size(),
                 in.layout.room_type);
    return 0;
  };
}

COFS_COMMAND("render", "Draw a layout top-down as PNG or SVG", setup_render);

}  // namespace
