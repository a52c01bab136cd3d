// The training loop of `cofs train`: AdamW with linear warm-up, gradient-norm clipping,
// teacher forcing over whole sequences, rotation augmentation, random object order and
// random masking per sample, periodic validation (best checkpoint by validation NLL),
// atomic checkpoints (last.pt every N steps, on SIGINT/SIGTERM and at the end), a JSONL
// log and a PNG plot of the curves. trainer.cpp's Trainer has one method per part: data
// order (EpochOrder), the step's batch, the step, gradient sync, validation, checkpoint,
// log.
//
// Every random draw is derived from (seed, step, sample), and torch's generator is
// re-seeded from (seed, step) before each step, so `resume` continues exactly: an
// interrupted-and-resumed run ends with the same parameters as an uninterrupted one.
//
// Data-parallel training (a Communicator of N processes, docs/distributed.md): every rank
// builds the step's global batch (training.batch_size rooms, the same as one process
// would) and runs its share of the rows; the gradients of each share's sum of token NLLs
// over the global token count are summed across the ranks, which is the one-process
// gradient. Parameters are broadcast from rank 0 at the start; validation is split over
// the ranks and reduced; only rank 0 writes logs and checkpoints. With dropout 0 a run of
// N processes ends with the parameters of one process up to float rounding, and resumes
// with any number of processes.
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
  bool resume = false;           // continue from out_dir/last.pt
  std::string device = "cpu";    // torch device string ("cpu", "cuda", "cuda:1")
  std::string command;           // recorded in the checkpoint and command.txt
  bool quiet = false;            // no progress bar (tests)
  int64_t stop_after_steps = 0;  // > 0: stop (with a checkpoint) after this many steps in
                                 // this invocation, as if interrupted (tests)
};

struct TrainResult {
  int64_t steps = 0;  // global step reached
  int epochs = 0;
  double last_train_loss = 0;  // mean NLL per token, last logging window
  double best_val_nll = 0;     // per token; 0 if never validated
  double last_val_nll = 0;
  double samples_per_s = 0;
  bool interrupted = false;
};

class Communicator;

// comm: the processes of a distributed run (nullptr: this process alone).
TrainResult train_model(const TrainConfig& cfg, const TrainOptions& opts,
                        Communicator* comm = nullptr);

// Sets the flag the loop polls; installed for SIGINT and SIGTERM by train_model.
void request_stop();

}  // namespace cofs
