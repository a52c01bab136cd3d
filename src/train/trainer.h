// The training loop of `cofs train`: AdamW with linear warm-up, gradient-norm clipping,
// teacher forcing over whole sequences, rotation augmentation, random object order and
// random masking per sample, periodic validation (best checkpoint by validation NLL),
// atomic checkpoints (last.pt every N steps, on SIGINT/SIGTERM and at the end), a JSONL
// log and a PNG plot of the curves.
//
// Every random draw is derived from (seed, step, sample), and torch's generator is
// re-seeded from (seed, step) before each step, so `resume` continues exactly: an
// interrupted-and-resumed run ends with the same parameters as an uninterrupted one.
//
// Output folder: last.pt, best.pt, train_log.jsonl, train_curves.png, config.yaml,
// command.txt.
#pragma once

#include <filesystem>
#include <string>

#include "train/train_config.h"

namespace cofs {

struct TrainOptions {
  std::filesystem::path out_dir;
  bool resume = false;         // continue from out_dir/last.pt
  std::string device = "cpu";  // torch device string ("cpu", "cuda", "cuda:1")
  std::string command;         // recorded in the checkpoint and command.txt
  bool quiet = false;          // no progress bar (tests)
  int64_t stop_after_steps = 0;  // > 0: stop (with a checkpoint) after this many steps in
                                 // this invocation, as if interrupted (tests)
};

struct TrainResult {
  int64_t steps = 0;            // global step reached
  int epochs = 0;
  double last_train_loss = 0;   // mean NLL per token, last logging window
  double best_val_nll = 0;      // per token; 0 if never validated
  double last_val_nll = 0;
  double samples_per_s = 0;
  bool interrupted = false;
};

TrainResult train_model(const TrainConfig& cfg, const TrainOptions& opts);

// Sets the flag the loop polls; installed for SIGINT and SIGTERM by train_model.
void request_stop();

}  // namespace cofs
