// `cofs strip CKPT -o OUT`: a weights-only copy of a training checkpoint (last.pt holds
// the optimizer state too, three times the size), with the same metadata: model config,
// classes, bounds, training state and the command that trained it. This is how a run's
// last.pt becomes a shipped models/<room>.pt. A run with training.ema_decay stores the
// average of its weights as the weights; --live copies the optimizer's own ones instead.
// --guard-chairs on|off records in the copy whether the guard's chair-at-table test suits
// the model (ModelMeta::guard_chairs: the default of generate, evaluate and the server).
// --fit-footprint-quantile Q [--fit-footprint-quantile-z QZ] --data DIR re-measures the
// class footprints of the fit term (network.translation_fit_footprint "class"; the trainer
// writes the 5th percentile of the training rooms' half sizes) at quantile Q of DIR's
// training rooms (the depths at QZ): a larger footprint makes the term steer a class away
// from more of the occupied floor (docs/quality.md, session 30). The weights stay as they
// are. --fit-footprint-class NAME=Q[,QZ] (repeatable) measures one class at its own
// quantiles (ModelConfig::class_footprint_quantile_by_class; session 31).
// --fit-weight-scale S multiplies the translation grid's fit_scale parameter by S: the fit
// term's weight at every cell, exp(fit_gate(h)) times fit_scale, S times as strong (a
// guidance scale on the learnt term; S = 1 leaves it as trained). --angle-fit-weight-scale S
// does the same to the yaw fit's scale (network.angle_fit; session 34). --angle-fit-overlap
// on|off turns the yaw fit's overlap penalty (network.angle_fit_overlap, session 35: the area a
// turned footprint covers of the floor objects drawn before it) on or off; on adds its weight
// (overlap_scale 1, overlap_gate 0: untrained), off drops it; --angle-fit-overlap-weight-scale S
// multiplies that weight by S. --angle-fit on|off adds the yaw fit itself (untrained) to a model
// without it, or drops it; --angle-fit-weight-scale 0 then leaves only the overlap term.
// --angle-fit-walls all|wall_standing picks the classes the wall penalty applies to
// (network.angle_fit_walls, session 36: wall_standing = beds and wall furniture, the classes
// of the orientation metric; all = every class, the gate left to learn that a chair ignores
// walls). --translation-grid G evaluates the translation grid (network.translation_grid) at G x G
// cells: its weights are per-cell 1x1 maps and a bilinear query of cell features and cell
// positions, the components' offsets and scales are in units of the cell, so the trained
// weights carry over; only the cell centres (buffers) are recomputed (session 38: a finer
// grid puts the fit term's look at the occupied floor at finer steps).
#include <spdlog/spdlog.h>

#include <torch/torch.h>

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "command.h"
#include "core/error.h"
#include "data/dataset.h"
#include "data/dataset_stats.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "sample/sampler.h"

namespace {

namespace fs = std::filesystem;

struct StripArgs {
  std::string input, output;
  bool half = false;
  bool live = false;
  std::string guard_chairs = "model";  // "model": as the input checkpoint has it
  double fit_quantile = -1.0;          // < 0: the class footprints as the input has them
  double fit_quantile_z = -1.0;        // < 0: as fit_quantile
  std::string data;                    // dataset whose training rooms give them
  std::vector<std::string> fit_class;  // NAME=Q[,QZ]: one class at its own quantiles
  double fit_weight_scale = 1.0;       // times the grid's fit_scale
  double angle_weight_scale = 1.0;     // times the yaw fit's scale
  std::string angle_fit;               // --angle-fit on|off (empty: as the input has it)
  std::string angle_overlap;           // --angle-fit-overlap on|off (empty: as the input has it)
  std::string angle_walls;  // --angle-fit-walls all|wall_standing (empty: as the input has it)
  double overlap_weight_scale = 1.0;  // times the yaw fit's overlap_scale
  int translation_grid = 0;           // > 0: the grid's G (0: as the input has it)
};

// Multiplies the translation grid's fit_scale parameter by `scale`; throws InputError where
// the model has no fit term.
void scale_fit_weight(cofs::LoadedModel& m, double scale) {
  auto& grid = m.model->translation_grid;
  if (!grid || !grid->fit_scale.defined()) {
    throw cofs::InputError(
        "--fit-weight-scale: the model has no fit term (network.translation_fit is off)");
  }
  torch::NoGradGuard no_grad;
  const double before = grid->fit_scale.item<double>();
  grid->fit_scale.mul_(scale);
  spdlog::info("translation_grid.fit_scale: {:.4f} -> {:.4f}", before,
               grid->fit_scale.item<double>());
}

// Multiplies the yaw fit's scale parameter by `scale`; throws InputError where the model has
// no yaw fit.
void scale_angle_fit_weight(cofs::LoadedModel& m, double scale) {
  auto& fit = m.model->angle_fit;
  if (!fit) {
    throw cofs::InputError(
        "--angle-fit-weight-scale: the model has no yaw fit (network.angle_fit is off)");
  }
  torch::NoGradGuard no_grad;
  const double before = fit->scale.item<double>();
  fit->scale.mul_(scale);
  spdlog::info("angle_fit.scale: {:.4f} -> {:.4f}", before, fit->scale.item<double>());
}

// A model of config `cfg` with every parameter and buffer of `from` that it has by name (the
// others, e.g. a weight that cfg adds, as created). The translation grid's buffers (its cell
// centres and their features) follow cfg's G: where G changed they stay as created.
cofs::CofsModel copy_into(cofs::CofsModel& from, const cofs::ModelConfig& cfg) {
  cofs::CofsModel to(cfg);
  torch::NoGradGuard no_grad;
  auto params = from->named_parameters();
  for (auto& p : to->named_parameters()) {
    if (const auto* src = params.find(p.key())) p.value().copy_(*src);
  }
  auto buffers = from->named_buffers();
  for (auto& b : to->named_buffers()) {
    const auto* src = buffers.find(b.key());
    if (src == nullptr) continue;
    if (src->sizes() != b.value().sizes()) {
      TORCH_CHECK(b.key().rfind("translation_grid.", 0) == 0, "copy_into: buffer ", b.key(), " is ",
                  src->sizes(), " in the input and ", b.value().sizes(), " in the copy");
      continue;
    }
    b.value().copy_(*src);
  }
  to->eval();
  return to;
}

// "NAME=Q" or "NAME=Q,QZ" -> (NAME, {Q} or {Q, QZ}); throws InputError naming the text.
std::pair<std::string, std::vector<double>> parse_class_quantile(const std::string& text) {
  const std::string what =
      "--fit-footprint-class expects NAME=Q or NAME=Q,QZ (quantiles in [0, 1]), got '" + text + "'";
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size()) throw cofs::InputError(what);
  std::vector<double> qs;
  size_t start = eq + 1;
  while (true) {
    const size_t comma = text.find(',', start);
    const std::string item =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(item, &used);
    } catch (const std::exception&) {
      throw cofs::InputError(what);
    }
    if (used != item.size() || !(v >= 0.0 && v <= 1.0)) throw cofs::InputError(what);
    qs.push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (qs.size() > 2) throw cofs::InputError(what);
  return {text.substr(0, eq), qs};
}

// The fit term's class footprints at quantile q (the depths at qz, q where negative) of the
// training rooms of `dir`, in the checkpoint's class order; throws InputError where the
// model has no class fit term.
void refit_class_footprints(cofs::ModelMeta& meta, const std::string& dir, double q, double qz,
                            const std::map<std::string, std::vector<double>>& by_class) {
  if (!meta.config.translation_fit || meta.config.translation_fit_footprint != "class") {
    throw cofs::InputError(
        "--fit-footprint-quantile: the model has no class footprint fit term "
        "(network.translation_fit_footprint is '" +
        meta.config.translation_fit_footprint + "')");
  }
  cofs::DatasetOptions dopt;
  dopt.splits = {"train"};
  const cofs::Dataset ds = cofs::Dataset::open(dir, dopt);
  // The rooms the trainer measures them on: those the model's capacity admits.
  const std::vector<cofs::Layout> rooms =
      ds.load_all(meta.config.max_objects, dir + " train", true);
  std::vector<double> fp =
      cofs::class_footprint_quantiles(rooms, meta.object_types, q, qz, by_class);
  const std::vector<double> old = meta.config.class_footprints;
  meta.config.class_footprints = std::move(fp);
  meta.config.class_footprint_quantile = q;
  meta.config.class_footprint_quantile_z = qz;
  meta.config.class_footprint_quantile_by_class = by_class;
  meta.config.validate();
  for (size_t c = 0; c < meta.object_types.size() && 2 * c + 1 < old.size(); ++c) {
    spdlog::info("footprint {}: half sizes {:.3f} x {:.3f} -> {:.3f} x {:.3f} m",
                 meta.object_types[c], old[2 * c], old[2 * c + 1],
                 meta.config.class_footprints[2 * c], meta.config.class_footprints[2 * c + 1]);
  }
}

cofs::cli::Runner setup_strip(CLI::App& app) {
  auto a = std::make_shared<StripArgs>();
  app.add_option("checkpoint", a->input, "checkpoint to copy (e.g. runs/bedroom/last.pt)")
      ->required();
  app.add_option("-o,--output", a->output, "weights-only checkpoint to write")->required();
  app.add_flag("--half", a->half, "store the weights as fp16 (loaded back as fp32)");
  app.add_flag(
      "--live", a->live,
      "copy the training run's own weights, not their moving average (training.ema_decay)");
  app.add_option("--guard-chairs", a->guard_chairs,
                 "record the default of the guard's chair-at-table test in the copy: on, off, "
                 "or model (as the input has it)")
      ->capture_default_str();
  app.add_option("--fit-footprint-quantile", a->fit_quantile,
                 "re-measure the class fit term's footprints at this quantile (0-1) of the "
                 "half sizes of --data's training rooms (the trainer's: 0.05)");
  app.add_option("--fit-footprint-quantile-z", a->fit_quantile_z,
                 "... and the footprints' depths (half sizes z) at this one (default: as "
                 "--fit-footprint-quantile)");
  app.add_option("--fit-footprint-class", a->fit_class,
                 "NAME=Q or NAME=Q,QZ: measure class NAME's footprint at its own quantiles "
                 "(repeatable; needs --fit-footprint-quantile for the others)")
      ->allow_extra_args(false);  // one value per use: a checkpoint after it stays positional
  app.add_option("--fit-weight-scale", a->fit_weight_scale,
                 "multiply the translation fit term's learnt weight (fit_scale) by this (> 0)");
  app.add_option("--angle-fit", a->angle_fit,
                 "on or off: add the yaw fit (network.angle_fit; its weights start untrained: "
                 "scale 1, gate 0) to a model without it, or drop it (and its overlap term)");
  app.add_option("--angle-fit-weight-scale", a->angle_weight_scale,
                 "multiply the yaw fit's learnt weight (angle_fit.scale) by this (>= 0; 0 turns "
                 "its wall penalty off, leaving the overlap term's)");
  app.add_option("--angle-fit-overlap", a->angle_overlap,
                 "on or off: the yaw fit also counts the area a turned footprint covers of the "
                 "floor objects drawn before it (network.angle_fit_overlap; its weight starts "
                 "at 1)");
  app.add_option("--angle-fit-overlap-weight-scale", a->overlap_weight_scale,
                 "multiply the yaw fit's overlap weight (angle_fit.overlap_scale) by this (> 0)");
  app.add_option("--angle-fit-walls", a->angle_walls,
                 "all or wall_standing: the classes the yaw fit's wall penalty applies to "
                 "(network.angle_fit_walls; wall_standing: beds and wall furniture only)");
  app.add_option("--translation-grid", a->translation_grid,
                 "evaluate the translation grid at G x G cells (its weights carry over)");
  app.add_option("--data", a->data, "dataset for --fit-footprint-quantile");
  return [a]() {
    const std::optional<bool> chairs = cofs::parse_guard_choice(a->guard_chairs, "--guard-chairs");
    if (a->fit_quantile > 1.0) {
      throw cofs::InputError("--fit-footprint-quantile must be in [0, 1], got " +
                             std::to_string(a->fit_quantile));
    }
    if (a->fit_quantile_z > 1.0) {
      throw cofs::InputError("--fit-footprint-quantile-z must be in [0, 1], got " +
                             std::to_string(a->fit_quantile_z));
    }
    if (a->fit_quantile_z >= 0.0 && a->fit_quantile < 0.0)
      throw cofs::InputError("--fit-footprint-quantile-z needs --fit-footprint-quantile");
    if (!(a->fit_weight_scale > 0.0 && a->fit_weight_scale < 1e3))
      throw cofs::InputError("--fit-weight-scale must be in (0, 1000), got " +
                             std::to_string(a->fit_weight_scale));
    if (!(a->angle_weight_scale >= 0.0 && a->angle_weight_scale < 1e3))
      throw cofs::InputError("--angle-fit-weight-scale must be in [0, 1000), got " +
                             std::to_string(a->angle_weight_scale));
    if (!(a->overlap_weight_scale > 0.0 && a->overlap_weight_scale < 1e3))
      throw cofs::InputError("--angle-fit-overlap-weight-scale must be in (0, 1000), got " +
                             std::to_string(a->overlap_weight_scale));
    std::map<std::string, std::vector<double>> by_class;
    for (const auto& text : a->fit_class) {
      auto [name, qs] = parse_class_quantile(text);
      if (!by_class.emplace(name, qs).second)
        throw cofs::InputError("--fit-footprint-class: class '" + name + "' given twice");
    }
    if (!by_class.empty() && a->fit_quantile < 0.0)
      throw cofs::InputError("--fit-footprint-class needs --fit-footprint-quantile");
    if (a->fit_quantile >= 0.0 && a->data.empty())
      throw cofs::InputError("--fit-footprint-quantile needs --data DIR (its training rooms)");
    if (a->fit_quantile < 0.0 && !a->data.empty())
      throw cofs::InputError("--data is only read by --fit-footprint-quantile");
    std::error_code ec;
    if (fs::exists(a->output, ec) && fs::equivalent(a->input, a->output, ec)) {
      throw cofs::InputError(a->output +
                             ": is the input checkpoint itself; write the copy elsewhere");
    }
    cofs::LoadedModel m = cofs::load_checkpoint(a->input, torch::kCPU);
    if (a->live && !cofs::load_live_weights(a->input, m.model)) {
      throw cofs::InputError(a->input +
                             ": has no live weights (only a run with training.ema_decay > 0 "
                             "writes them, in last.pt)");
    }
    if (chairs) m.meta.guard_chairs = *chairs;
    if (!a->angle_fit.empty()) {
      if (a->angle_fit != "on" && a->angle_fit != "off")
        throw cofs::InputError("--angle-fit expects on or off, got '" + a->angle_fit + "'");
      const bool on = a->angle_fit == "on";
      if (m.meta.config.angle_fit != on) {
        m.meta.config.angle_fit = on;
        if (!on) m.meta.config.angle_fit_overlap = false;
        m.meta.config.validate();  // on: it needs occupancy and the paper's attribute order
      }
      spdlog::info("angle_fit: {}", a->angle_fit);
    }
    if (!a->angle_overlap.empty()) {
      if (a->angle_overlap != "on" && a->angle_overlap != "off")
        throw cofs::InputError("--angle-fit-overlap expects on or off, got '" + a->angle_overlap +
                               "'");
      if (!m.meta.config.angle_fit)
        throw cofs::InputError(
            "--angle-fit-overlap: the model has no yaw fit (network.angle_fit is off)");
      m.meta.config.angle_fit_overlap = a->angle_overlap == "on";
      spdlog::info("angle_fit_overlap: {}", a->angle_overlap);
    }
    if (!a->angle_walls.empty()) {
      if (!m.meta.config.angle_fit)
        throw cofs::InputError(
            "--angle-fit-walls: the model has no yaw fit (network.angle_fit is off)");
      m.meta.config.angle_fit_walls = a->angle_walls;
      m.meta.config.angle_fit_wall_classes = a->angle_walls == "wall_standing"
                                                 ? cofs::wall_standing_flags(m.meta.object_types)
                                                 : std::vector<int>{};
      m.meta.config.validate();  // names a value other than all or wall_standing
      int n = 0;
      for (int f : m.meta.config.angle_fit_wall_classes) n += f;
      spdlog::info("angle_fit_walls: {} ({} classes)", a->angle_walls,
                   a->angle_walls == "wall_standing" ? n : m.meta.config.n_classes);
    }
    if (a->translation_grid != 0) {
      if (m.meta.config.translation_grid == 0)
        throw cofs::InputError(
            "--translation-grid: the model has no translation grid (network.translation_grid is "
            "0)");
      spdlog::info("translation_grid: {} -> {}", m.meta.config.translation_grid,
                   a->translation_grid);
      m.meta.config.translation_grid = a->translation_grid;
      m.meta.config.validate();  // names a G outside [2, 128]
    }
    // One model of the new config (the yaw fit or its overlap weight added or dropped, its
    // wall classes changed, the grid's G changed).
    if (m.meta.config.translation_grid != m.model->config().translation_grid ||
        m.meta.config.angle_fit != m.model->config().angle_fit ||
        m.meta.config.angle_fit_overlap != m.model->config().angle_fit_overlap ||
        m.meta.config.angle_fit_walls != m.model->config().angle_fit_walls)
      m.model = copy_into(m.model, m.meta.config);
    if (a->fit_quantile >= 0.0)
      refit_class_footprints(m.meta, a->data, a->fit_quantile, a->fit_quantile_z, by_class);
    if (a->fit_weight_scale != 1.0) scale_fit_weight(m, a->fit_weight_scale);
    if (a->angle_weight_scale != 1.0) scale_angle_fit_weight(m, a->angle_weight_scale);
    if (a->overlap_weight_scale != 1.0) {
      auto& fit = m.model->angle_fit;
      if (!fit || !fit->overlap_gate) {
        throw cofs::InputError(
            "--angle-fit-overlap-weight-scale: the model has no overlap weight "
            "(network.angle_fit_overlap is off; --angle-fit-overlap on adds it)");
      }
      torch::NoGradGuard no_grad;
      const double before = fit->overlap_scale.item<double>();
      fit->overlap_scale.mul_(a->overlap_weight_scale);
      spdlog::info("angle_fit.overlap_scale: {:.4f} -> {:.4f}", before,
                   fit->overlap_scale.item<double>());
    }
    m.meta.derived_by.push_back(cofs::cli::global_options().command_line);
    cofs::save_checkpoint(a->output, m.model, m.meta, nullptr, a->half);
    cofs::load_checkpoint(a->output, torch::kCPU);  // what was written loads back
    spdlog::info("wrote {} ({} bytes, from {} bytes; guard_chairs {})", a->output,
                 fs::file_size(a->output), fs::file_size(a->input),
                 m.meta.guard_chairs ? "on" : "off");
    return 0;
  };
}

COFS_COMMAND("strip", "Write a weights-only copy of a checkpoint (no optimizer state)",
             setup_strip);

}  // namespace
