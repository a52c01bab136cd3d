// The evaluation pipeline of `cofs evaluate` (the COFS paper's protocol, after ATISS):
// for every floor plan of the test split, each system (a checkpoint with a refresh
// mode) generates one layout with the ground-truth object count; ground truth and
// generated layouts are rendered with the same top-down renderer (fid_render_options:
// 256x256, the ATISS window) and scored with the metrics of metrics.h, FID/KID on
// features.h's networks and the classifier of cas.h. The test-set NLL is the trainer's
// validation pass (teacher forcing, the training config's masking and seeds) on the test
// rooms. Several systems side by side share the ground truth and its renders.
//
// Output folder (written atomically, AtomicDir): report.md, report.json,
// class_histograms.png, renders_grid.png, attribute_histograms.png.
//
// Sharded (a Slurm array, a Kubernetes indexed job): with `shard` I/N the run generates
// only the generation batches b with b mod N == I (batch b is seeded by b alone, so a
// shard's layouts are those of the whole run) and the test NLL of the validation batches
// v with v mod N == I, and writes a shard folder instead of a report: shard.json (the
// options, the guard counts, the NLL sums) and layouts/s<system>/<room index>.json.
// `merge` (the shard folders of one sharded run, every I of N once) then loads those
// layouts and sums in place of generating, checks they belong to these options and test
// rooms, and computes every metric on the whole set: the report of the unsharded run
// (timings aside: the batch-1 time is measured by the merge).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "eval/cas.h"
#include "eval/metrics.h"
#include "sample/chunked.h"
#include "sample/sampler.h"

namespace cofs {

struct EvalOptions {
  std::vector<std::filesystem::path> models;               // checkpoints (first = the main one)
  std::vector<Refresh> refresh_modes = {Refresh::kToken};  // each model x each mode
  std::filesystem::path data;                              // ATISS-format dataset folder
  std::string split = "test";
  std::filesystem::path out;  // report folder
  bool overwrite = false;     // replace an existing report folder
  int max_rooms = 0;          // 0 = every room of the split
  int batch_size = 32;        // requests per Sampler::sample call
  uint64_t seed = 1;
  // How every system samples: the temperature and the plausibility guard of `generate`
  // (max_retries 0, SamplingConfig's default, is the paper's raw sampler, the default of
  // an evaluation). Its refresh is each system's and its seed is mixed from `seed` per
  // generation batch.
  SamplingConfig sampling;
  std::string device = "cpu";
  // FID / KID
  std::filesystem::path inception;    // clean-fid's inception-2015-12-05.pt
  std::filesystem::path feature_net;  // any TorchScript (N,3,H,W) 0..255 -> (N,F); not Inception
  int fid_repeats = 10;               // ATISS: 10
  int kid_subsets = 100;              // clean-fid: 100
  int kid_subset_size = 1000;         // clean-fid: 1000
  int feature_batch = 32;
  // CAS
  bool cas = true;
  CasOptions cas_options;
  // Before CAS, the same classifier on ground truth vs its shuffled positions (cas.h);
  // CAS is flagged as not meaningful when that accuracy is below the threshold.
  bool cas_sanity = true;
  double cas_sanity_threshold = kCasSanityThreshold;
  // physical plausibility
  PhysicalOptions physical;
  // timing and plots
  int timing_rooms = 10;  // layouts generated one at a time (batch-1 time)
  int grid_rooms = 6;     // floor plans in renders_grid.png
  bool nll = true;        // teacher-forced test NLL
  bool quiet = false;     // no progress bars (tests)
  std::string command;    // recorded in the report
  // Sharding (see the top of the file): this process's share, or the shard folders to merge.
  Shard shard;
  std::vector<std::filesystem::path> merge;
  void validate() const;  // InputError naming the option
};

struct EvalSummary {
  std::filesystem::path report_dir;
  std::string report_json;  // the report.json text
  double seconds = 0;
};

// Runs the whole evaluation and writes the report folder. Bad inputs (missing files,
// models of another room type, feature networks with a wrong output) are InputErrors.
EvalSummary run_evaluation(const EvalOptions& opts);

}  // namespace cofs
