#include "sampling_cli.h"

#include "command.h"

#include <filesystem>

#include "core/error.h"
#include "export/gltf.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"
#include "layout_input.h"
#include "render/render.h"
#include "runtime/device.h"
#include "synth/synth.h"

namespace cofs::cli {

namespace fs = std::filesystem;

void add_model_options(CLI::App& app, ModelArgs& a) {
  app.add_option("--model", a.model, "checkpoint (default: the shipped models/<room-type>.pt)");
  app.add_option("--room-type", a.room_type,
                 "bedroom, livingroom, diningroom, library (picks the shipped model)");
  app.add_option("--device", a.device, "cpu, cuda, cuda:N")->capture_default_str();
}

void add_sampling_options(CLI::App& app, SamplingArgs& a) {
  app.add_option("--seed", a.seed, "random seed (same seed, same output)")
      ->check(non_negative())
      ->capture_default_str();
  app.add_option("--temperature", a.temperature, "sampling temperature")->capture_default_str();
  app.add_option(
         "--refresh", a.refresh,
         "encoder re-run: token (the paper's sampler), object, once (standard conditional sampler)")
      ->capture_default_str();
  app.add_option("--max-retries", a.max_retries,
                 "plausibility guard: resample an object that collides, leaves the floor or (wall "
                 "furniture) "
                 "turns its back away from its nearest wall, up to R times (beyond the paper; 0 = "
                 "the paper's "
                 "raw sampler)")
      ->capture_default_str();
  add_guard_options(app, a.guard);
}

void add_guard_options(CLI::App& app, GuardArgs& a) {
  app.add_flag(
      "--no-orientation-guard", a.no_orientation_guard,
      "the guard checks collisions and the floor only, not which way wall furniture faces");
  app.add_flag(
      "--no-rules-guard", a.no_rules_guard,
      "the guard checks footprint overlaps above 0.05 m^2 and corners 0.1 m out of the floor "
      "only, "
      "not the rules checker's stricter overlap, outside-floor and below-floor tests");
  app.add_flag("--no-relations-guard", a.no_relations_guard,
               "the guard does not resample an object that breaks the rules checker's relations "
               "(wall furniture and beds with the back against a wall, chairs facing their "
               "table, nightstands beside the bed's head, TV stands faced by a sofa or bed)");
  app.add_option("--guard-chairs", a.guard_chairs,
                 "with the guard: resample a dining, plain or dressing chair drawn after a table "
                 "that stands at none, and draw one that no table came to again at the end "
                 "(two or more in a room without a table get one in the first one's place; "
                 "left out if it still stands at none): model (as the checkpoint records; on "
                 "for the shipped dining and library models), on, off")
      ->capture_default_str();
  app.add_flag("--no-heights-guard", a.no_heights_guard,
               "the guard does not resample a floor object floating above the floor (cabinets, "
               "shelves and TV stands may hang on a wall anyway) or a lamp at a wrong height");
  app.add_flag("--no-key-piece", a.no_key_piece,
               "with the guard and no --condition: the first object's class is not drawn among "
               "the room's key pieces (bed, sofa, dining table), so a room may come without one");
  app.add_flag("--exact-retries", a.exact_retries,
               "with --refresh token: the guard's retries re-run the encoder before every token, "
               "as the first draw does (by default once per retry, as --refresh object)");
  app.add_option("--snap-yaw", a.snap_yaw_deg,
                 "with the guard: a drawn yaw within DEG degrees of the floor plan's wall "
                 "directions is turned onto them (0 = off)")
      ->capture_default_str();
  app.add_flag("--keep-unresolved", a.keep_unresolved,
               "keep an object that is still implausible after the last retry (by default it is "
               "left out, unless the condition fixed it or it is the room's only bed, sofa or "
               "table)");
}

void GuardArgs::apply(SamplingConfig& c) const {
  c.guard_orientation = !no_orientation_guard;
  c.guard_rules = !no_rules_guard;
  c.guard_relations = !no_relations_guard;
  c.key_piece_first = !no_key_piece;
  c.guard_heights = !no_heights_guard;
  c.exact_retries = exact_retries;
  c.drop_unresolved = !keep_unresolved;
  c.guard_chairs = parse_guard_choice(guard_chairs, "--guard-chairs");
  c.snap_yaw_deg = snap_yaw_deg;
}

void add_output_options(CLI::App& app, OutputArgs& a, bool required) {
  auto* o = app.add_option("--out", a.out, "output folder");
  if (required) o->required();
  app.add_flag("--glb", a.glb, "also write glTF binary (.glb)");
  app.add_flag("--no-png", a.no_png, "do not render PNGs");
  app.add_option("--png-size", a.png_size, "PNG size in pixels")->capture_default_str();
}

std::unique_ptr<ModelSession> open_model(const ModelArgs& a) {
  std::string path = a.model;
  if (path.empty() && a.room_type.empty()) {
    throw InputError("give --model CKPT or --room-type ROOM (for the shipped model)");
  }
  if (path.empty()) {
    room_type(a.room_type);  // an unknown room type is its own error
    try {
      path = shipped_model_path(a.room_type);
    } catch (const InputError& e) {
      throw InputError(std::string(e.what()) + "; pass --model");
    }
  }
  return open_model_session(path, parse_device(a.device), a.room_type);
}

SamplingConfig sampling_config(const SamplingArgs& a) {
  SamplingConfig c;
  c.seed = a.seed;
  c.temperature = a.temperature;
  c.refresh = parse_refresh(a.refresh);
  c.max_retries = a.max_retries;
  a.guard.apply(c);
  c.validate();
  return c;
}

FloorPlan floor_for(const std::string& path, const std::string& rt, uint64_t seed) {
  if (!path.empty()) {
    const LayoutInput in = read_layout_input(path, rt);
    if (in.layout.floor.empty()) throw InputError(path + ": has no floor plan");
    return in.layout.floor;
  }
  return synth_room(room_type(rt), seed, 0).floor;
}

std::unique_ptr<FileBatch> open_output(const OutputArgs& a) {
  if (!a.no_png) check_render_size(a.png_size, "--png-size");
  if (a.out.empty()) throw InputError("--out: give an output folder");
  try {
    return std::make_unique<FileBatch>(a.out);
  } catch (const InputError& e) {
    rethrow_with_context("--out", e);
  }
}

std::vector<std::string> write_layouts(const std::vector<Layout>& layouts, const OutputArgs& a,
                                       const std::string& stem, FileBatch& batch,
                                       FurnitureCatalog* furniture,
                                       const std::vector<int64_t>* indices) {
  if (indices != nullptr && indices->size() != layouts.size()) {
    throw std::logic_error("write_layouts: " + std::to_string(indices->size()) + " indices for " +
                           std::to_string(layouts.size()) + " layouts");
  }
  const bool glb = a.glb || furniture != nullptr;
  const GlbOptions glb_opts = glb_options(a.furniture, furniture);
  GlbSummary summary;
  std::vector<std::string> paths;
  RenderOptions ro;
  ro.size = a.png_size;
  ro.labels = true;
  ro.legend = true;
  for (size_t i = 0; i < layouts.size(); ++i) {
    const std::string base = indices != nullptr    ? stem + "_" + std::to_string((*indices)[i])
                             : layouts.size() == 1 ? stem
                                                   : stem + "_" + std::to_string(i);
    write_scene_json(batch.stage(base + ".json"), layouts[i]);
    if (!a.no_png) render_png(layouts[i], batch.stage(base + ".png"), ro);
    if (glb) write_glb(layouts[i], batch.stage(base + ".glb"), glb_opts, &summary);
    paths.push_back((fs::path(a.out) / (base + ".json")).string());
  }
  if (furniture != nullptr) log_furniture_summary(summary);
  return paths;
}

}  // namespace cofs::cli
