// Speed of the sampler and of a training step, measured in one run (`cofs bench`):
// sampling latency at batch 1 and throughput at a larger batch for chosen room types,
// object counts k and refresh modes; training samples/s at a fixed k; peak resident
// memory after each part; and the rate of plain GEMMs measured in the same process, so
// that the numbers can be read against what the BLAS achieves on this machine.
//
// The network is the paper configuration with random weights by default (the cost does
// not depend on the weights): the network section of configs/<room>.yaml, found in the
// working directory or next to the executable (ModelConfig's defaults, the same network,
// when neither is there), or of the YAML `network_config` names; or any checkpoint.
// Results are a JSON object (see run_bench) and a printed table.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <ostream>
#include <string>
#include <vector>

#include "sample/sampler.h"

namespace cofs {

struct BenchRoom {
  std::string room_type;    // "bedroom", "livingroom", ...
  std::vector<int> counts;  // object counts k to sample
};

struct BenchOptions {
  std::string model_path;      // checkpoint; empty = random weights (paper configuration)
  std::string network_config;  // YAML with a network section (random weights only); empty =
                               // configs/<room>.yaml
  std::vector<BenchRoom> rooms = {{"bedroom", {5, 8, 12}}, {"livingroom", {12, 21}}};
  std::vector<Refresh> modes = {Refresh::kToken, Refresh::kObject, Refresh::kOnce};
  int latency_repeats = 3;    // batch-1 runs per configuration (the median is reported)
  int throughput_batch = 64;  // 0 = no throughput runs
  int throughput_repeats = 1;
  int train_batch = 32;  // 0 = no training runs
  int train_k = 8;       // objects in every training room
  int train_steps = 3;   // timed optimizer steps (after one warm-up step)
  // One training row per entry: the step's rows split over this many threads
  // (train/parallel_grad.h, training.workers).
  std::vector<int> train_workers = {1};
  uint64_t seed = 1;
  bool use_cache = true;          // SamplingConfig::use_cache
  bool compare_uncached = false;  // also run every sampling configuration without the cache
  // Weight panels of the sampler's linear layers (model/packed_linear.h), one set of
  // sampling rows each, in this order: "auto" (what users get: binary16 panels where every
  // weight of a layer is exactly a half, as in a checkpoint from `cofs strip --half`),
  // "float" (float panels whatever the weights), "half" (the weights rounded to binary16 in
  // place first, as `cofs strip --half` stores them, then binary16 panels), "int8" (8-bit
  // rows, as `cofs --int8`: quantised weights and activations, not bit-identical).
  std::vector<std::string> panels = {"auto"};
  // The short version: bedroom k = 8 only, batch 8 instead of 64, one repeat, one
  // training step.
  void make_quick();
  void validate() const;  // InputError naming the bad field
};

// Runs everything the options ask for, printing one line per measurement to `log`
// (nullptr: silent), and returns the results:
//   {"runtime": {...}, "model": {...}, "gemm": [...], "sampling": [...],
//    "training": [...], "peak_rss_mb": {...}}
nlohmann::json run_bench(const BenchOptions& opts, std::ostream* log);

// The results as an aligned text table.
std::string bench_table(const nlohmann::json& results);

// Peak resident set size of this process so far, MiB.
double peak_rss_mib();

}  // namespace cofs
