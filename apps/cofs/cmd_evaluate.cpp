// `cofs evaluate`: the paper's evaluation of one or more checkpoints on a dataset's test
// split (KL, FID/KID, CAS, collisions, out-of-boundary rate, rule score, test NLL,
// synthesis time, parameters); writes report.md, report.json and plots to --out.
#include <spdlog/spdlog.h>

#include <iostream>
#include <memory>
#include <set>
#include <sstream>

#include "command.h"
#include "core/error.h"
#include "eval/evaluate.h"
#include "sampling_cli.h"

namespace {

using namespace cofs;

struct EvaluateArgs {
  std::string model;
  std::vector<std::string> compare;
  std::vector<std::string> refresh;
  std::string refresh_modes;
  cofs::cli::GuardArgs guard;  // the guard's switches (with --max-retries)
  std::string data, split = "test", out;
  std::string inception, feature_net, alexnet;
  bool no_cas = false, no_nll = false, no_cas_sanity = false;
  std::string cas_preset = "atiss", cas_net = "alexnet";
  CasOptions cas;  // explicit --cas-* values; they override the preset's
  std::string shard;
  std::vector<std::string> merge;
  EvalOptions opts;
};

COFS_COMMAND(
    "evaluate", "Evaluate checkpoints on a test split (KL, FID/KID, CAS, collisions, NLL, time)",
    [](CLI::App& app) {
      auto a = std::make_shared<EvaluateArgs>();
      EvalOptions& o = a->opts;
      app.add_option("--model", a->model, "checkpoint to evaluate")->required();
      app.add_option("--compare", a->compare,
                     "another checkpoint to put side by side (repeatable)");
      app.add_option("--data", a->data, "ATISS-format dataset folder")->required();
      app.add_option("--split", a->split, "split to evaluate on")->capture_default_str();
      app.add_option("--out", a->out, "report folder (report.md, report.json, plots)")->required();
      app.add_flag("--overwrite", o.overwrite, "replace an existing report folder");
      app.add_option("--max-rooms", o.max_rooms,
                     "evaluate only the first N rooms of the split (0 = all)")
          ->capture_default_str();
      app.add_option("--batch-size", o.batch_size, "generation requests per sampler call")
          ->capture_default_str();
      app.add_option("--seed", o.seed, "sampling seed")
          ->check(cofs::cli::non_negative())
          ->capture_default_str();
      app.add_option("--temperature", o.sampling.temperature, "sampling temperature")
          ->capture_default_str();
      app.add_option(
             "--max-retries", o.sampling.max_retries,
             "plausibility guard as in generate (0 = the paper's raw sampler, the default here)")
          ->capture_default_str();
      cofs::cli::add_guard_options(app, a->guard);  // as generate's
      app.add_option("--device", o.device, "torch device (cpu, cuda, cuda:N)")
          ->capture_default_str();
      app.add_option("--refresh", a->refresh,
                     "refresh mode token|object|once (repeatable; default token)");
      app.add_option("--refresh-modes", a->refresh_modes,
                     "comma-separated refresh modes, e.g. token,once");
      app.add_option("--inception", a->inception,
                     "clean-fid's Inception-v3 TorchScript inception-2015-12-05.pt (without it "
                     "FID/KID are skipped)");
      app.add_option("--feature-net", a->feature_net,
                     "any TorchScript (N,3,H,W) 0..255 -> (N,F) feature network instead of "
                     "Inception (reported as such)");
      app.add_option("--fid-repeats", o.fid_repeats, "FID/KID resampling repeats (ATISS: 10)")
          ->capture_default_str();
      app.add_option("--kid-subsets", o.kid_subsets, "KID subsets (clean-fid: 100)")
          ->capture_default_str();
      app.add_option("--kid-subset-size", o.kid_subset_size, "KID subset size (clean-fid: 1000)")
          ->capture_default_str();
      app.add_option("--alexnet", a->alexnet,
                     "ImageNet AlexNet for CAS: TorchScript of torchvision's alexnet, or "
                     "torch.save(dict(state_dict)) "
                     "(without it the classifier is trained from scratch)");
      app.add_option("--cas-preset", a->cas_preset,
                     "CAS settings: atiss (ATISS's protocol: AlexNet, 256 px, 10 epochs, 10 "
                     "repeats, batch 256, Adam "
                     "1e-4, no augmentation; meant for --alexnet ImageNet weights) or cpu (NOT "
                     "ATISS, chosen by measurement "
                     "for a CPU without ImageNet weights: small CNN, 64 px, 30 epochs, 3 repeats, "
                     "batch 16, Adam 1e-3, "
                     "flip/rotation augmentation; see src/eval/cas.h). The --cas-* options below "
                     "override the preset")
          ->capture_default_str();
      app.add_option("--cas-net", a->cas_net,
                     "CAS classifier: alexnet (ATISS) or small (not ATISS: 4 conv3x3+BN blocks, "
                     "for CPU runs from scratch)");
      app.add_option("--cas-epochs", a->cas.epochs, "CAS training epochs (ATISS: 10)");
      app.add_option("--cas-repeats", a->cas.repeats, "CAS repeats (ATISS: 10)");
      app.add_option("--cas-size", a->cas.image_size, "CAS input size in pixels (ATISS: 256)");
      app.add_option("--cas-batch", a->cas.batch_size, "CAS batch size (ATISS: 256)");
      app.add_option("--cas-lr", a->cas.lr, "CAS Adam learning rate (ATISS: 1e-4)");
      app.add_option(
          "--cas-augment", a->cas.augment,
          "CAS: random flips / quarter turns of the training renders, true|false (ATISS: false)");
      app.add_flag("--no-cas", a->no_cas, "skip the classification accuracy score");
      app.add_flag("--no-cas-sanity", a->no_cas_sanity,
                   "skip the CAS sanity check (the classifier on ground truth vs the same rooms "
                   "with shuffled object "
                   "positions, run before CAS; CAS is flagged as not meaningful when it fails)");
      app.add_option("--cas-sanity-threshold", o.cas_sanity_threshold,
                     "sanity-check accuracy below which CAS is flagged as not meaningful")
          ->capture_default_str();
      app.add_flag("--no-nll", a->no_nll, "skip the teacher-forced test NLL");
      app.add_option("--collision-area", o.physical.collision_area,
                     "footprint overlap (m^2) counted as a collision")
          ->capture_default_str();
      app.add_option("--outside-margin", o.physical.outside_margin,
                     "metres a footprint may leave the floor plan")
          ->capture_default_str();
      app.add_option("--timing-rooms", o.timing_rooms,
                     "layouts generated one at a time for the batch-1 time")
          ->capture_default_str();
      app.add_option("--grid-rooms", o.grid_rooms, "floor plans shown in renders_grid.png")
          ->capture_default_str();
      app.add_option(
          "--shard", a->shard,
          "I/N: generate only generation batches b with b mod N == I (and that share of the NLL) "
          "and write "
          "a shard folder to --out instead of a report; combine the N folders with --merge");
      app.add_option("--merge", a->merge,
                     "shard folders of one sharded run (every I of N once): the report of the "
                     "whole run from their "
                     "layouts, with the same --model/--data/options as the shards");
      return [a, &app]() {
        EvalOptions& opts = a->opts;
        if (!a->shard.empty()) opts.shard = parse_shard(a->shard);
        for (const auto& m : a->merge) opts.merge.emplace_back(m);
        opts.models.push_back(a->model);
        for (const auto& m : a->compare) opts.models.push_back(m);
        std::vector<std::string> modes = a->refresh;
        std::stringstream ss(a->refresh_modes);
        for (std::string m; std::getline(ss, m, ',');) {
          if (!m.empty()) modes.push_back(m);
        }
        if (!modes.empty()) {
          opts.refresh_modes.clear();
          std::set<std::string> seen;
          for (const auto& m : modes) {
            if (seen.insert(m).second) opts.refresh_modes.push_back(parse_refresh(m));
          }
        }
        a->guard.apply(opts.sampling);
        opts.data = a->data;
        opts.split = a->split;
        opts.out = a->out;
        opts.inception = a->inception;
        opts.feature_net = a->feature_net;
        // CAS: the preset, then the explicit --cas-* options.
        opts.cas_options = cas_preset(a->cas_preset);
        if (app.count("--cas-net") > 0) opts.cas_options.net = parse_cas_net(a->cas_net);
        if (app.count("--cas-epochs") > 0) opts.cas_options.epochs = a->cas.epochs;
        if (app.count("--cas-repeats") > 0) opts.cas_options.repeats = a->cas.repeats;
        if (app.count("--cas-size") > 0) opts.cas_options.image_size = a->cas.image_size;
        if (app.count("--cas-batch") > 0) opts.cas_options.batch_size = a->cas.batch_size;
        if (app.count("--cas-lr") > 0) opts.cas_options.lr = a->cas.lr;
        if (app.count("--cas-augment") > 0) opts.cas_options.augment = a->cas.augment;
        opts.cas_options.alexnet_weights = a->alexnet;
        opts.cas = !a->no_cas;
        opts.cas_sanity = !a->no_cas_sanity;
        opts.nll = !a->no_nll;
        opts.command = cofs::cli::global_options().command_line;
        const EvalSummary s = run_evaluation(opts);
        if (!opts.shard.whole()) {
          std::cout << (s.report_dir / "shard.json").string() << "\n";
          return 0;
        }
        spdlog::info("report written to {} in {:.1f} s", s.report_dir.string(), s.seconds);
        std::cout << (s.report_dir / "report.md").string() << "\n";
        return 0;
      };
    });

}  // namespace
