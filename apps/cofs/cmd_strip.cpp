// `cofs strip CKPT -o OUT`: a weights-only copy of a training checkpoint (last.pt holds
// the optimizer state too, three times the size), with the same metadata: model config,
// classes, bounds, training state and the command that trained it. This is how a run's
// last.pt becomes a shipped models/<room>.pt. A run with training.ema_decay stores the
// average of its weights as the weights; --live copies the optimizer's own ones instead.
// --guard-chairs on|off records in the copy whether the guard's chair-at-table test suits
// the model (ModelMeta::guard_chairs: the default of generate, evaluate and the server).
#include <spdlog/spdlog.h>

#include <torch/torch.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "command.h"
#include "core/error.h"
#include "model/checkpoint.h"
#include "sample/sampler.h"

namespace {

namespace fs = std::filesystem;

struct StripArgs {
  std::string input, output;
  bool half = false;
  bool live = false;
  std::string guard_chairs = "model";  // "model": as the input checkpoint has it
};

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
  return [a]() {
    const std::optional<bool> chairs = cofs::parse_guard_choice(a->guard_chairs, "--guard-chairs");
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
