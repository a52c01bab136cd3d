// `cofs train`: trains a COFS model on an ATISS-format dataset (see src/train/trainer.h).
#include <spdlog/spdlog.h>

#include "command.h"
#include "core/error.h"
#include "dist/communicator.h"
#include "dist/launch_env.h"
#include "train/plot.h"
#include "train/trainer.h"

namespace {

struct TrainArgs {
  std::string config, data, out, device = "cpu", init_from;
  std::vector<std::string> sets;
  bool resume = false;
  int64_t max_steps = -1;
  int64_t seed = -1;
  cofs::DistOptions dist;
};

COFS_COMMAND("train", "Train a COFS model on an ATISS-format dataset", [](CLI::App& app) {
  auto a = std::make_shared<TrainArgs>();
  app.add_option("--config", a->config, "YAML config (configs/<room>.yaml)");
  app.add_option("--data", a->data, "dataset folder (overrides data.dataset)");
  app.add_option("--out", a->out, "output folder for checkpoints, log and plot")->required();
  app.add_option("--set", a->sets, "override a config key: section.key=value (repeatable)");
  app.add_flag("--resume", a->resume, "continue from OUT/last.pt");
  app.add_option("--init-from", a->init_from, "transfer learning: initialise from this checkpoint");
  app.add_option("--device", a->device, "cpu, cuda, cuda:N")->capture_default_str();
  app.add_option("--seed", a->seed, "overrides training.seed")->check(cofs::cli::non_negative());
  app.add_option("--max-steps", a->max_steps, "overrides training.max_steps");
  app.add_option(
         "--dist-store", a->dist.store,
         "distributed runs (RANK/WORLD_SIZE or Slurm variables set): rendezvous through tcp "
         "(MASTER_ADDR:MASTER_PORT) or file:PATH on a shared disk")
      ->capture_default_str();
  app.add_option("--dist-timeout", a->dist.timeout_s,
                 "seconds a rendezvous or collective may wait for the others")
      ->capture_default_str();
  return [a]() {
    a->dist.validate();
    const cofs::LaunchEnv env = cofs::launch_env();
    cofs::TrainConfig cfg;
    if (!a->config.empty()) cfg = cofs::TrainConfig::from_yaml_file(a->config);
    for (const auto& s : a->sets) cfg.apply_override(s);
    if (!a->data.empty()) cfg.dataset = a->data;
    if (!a->init_from.empty()) cfg.init_from = a->init_from;
    if (a->seed >= 0) cfg.seed = static_cast<uint64_t>(a->seed);
    if (a->max_steps >= 0) cfg.max_steps = a->max_steps;
    cofs::TrainOptions opts;
    opts.out_dir = a->out;
    opts.resume = a->resume;
    opts.device = a->device;
    opts.command = cofs::cli::global_options().command_line;
    std::unique_ptr<cofs::Communicator> comm;
    if (env.distributed()) {
      comm = std::make_unique<cofs::Communicator>(env, a->dist);
      if (!comm->is_main()) spdlog::set_level(spdlog::level::warn);  // rank 0 speaks for the run
    }
    const cofs::TrainResult r = cofs::train_model(cfg, opts, comm.get());
    spdlog::info("done: step {}, train loss {:.4f}, best val NLL {:.4f}, {:.1f} samples/s", r.steps,
                 r.last_train_loss, r.best_val_nll, r.samples_per_s);
    return r.interrupted ? 130 : 0;
  };
});

struct PlotArgs {
  std::string log, out;
};

COFS_COMMAND("plot", "Plot a training log (train_log.jsonl) as a PNG", [](CLI::App& app) {
  auto a = std::make_shared<PlotArgs>();
  app.add_option("log", a->log, "train_log.jsonl")->required();
  app.add_option("-o,--out", a->out, "output PNG")->required();
  return [a]() {
    cofs::plot_training_log(a->log, a->out);
    return 0;
  };
});

}  // namespace
