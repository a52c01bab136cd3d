// `cofs bench`: sampling latency (batch 1) and throughput (batch 64) per room type, object
// count and refresh mode, training samples/s, peak RSS and a GEMM rate, in one run (the
// logic is src/sample/bench.cpp). Paper configuration with random weights unless
// --model names a checkpoint. Prints a table; --json writes the results.
#include <nlohmann/json.hpp>

#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "command.h"
#include "core/error.h"
#include "core/file_io.h"
#include "core/parse.h"
#include "sample/bench.h"

namespace {

using namespace cofs;

// "bedroom:5,8,12;livingroom:12,21"
std::vector<BenchRoom> parse_rooms(const std::string& s) {
  std::vector<BenchRoom> rooms;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ';')) {
    if (item.empty()) continue;
    const auto colon = item.find(':');
    if (colon == std::string::npos)
      throw InputError("--rooms: expected ROOM:K,K,... in '" + item + "'");
    BenchRoom r;
    r.room_type = item.substr(0, colon);
    std::stringstream ks(item.substr(colon + 1));
    std::string k;
    while (std::getline(ks, k, ',')) {
      const auto n = parse_integer_in(k, 1, 1000);
      if (!n) throw InputError("--rooms: '" + k + "' is not an object count in [1, 1000]");
      r.counts.push_back(static_cast<int>(*n));
    }
    rooms.push_back(std::move(r));
  }
  return rooms;
}

std::vector<Refresh> parse_modes(const std::string& s) {
  std::vector<Refresh> modes;
  std::stringstream ss(s);
  std::string m;
  while (std::getline(ss, m, ',')) modes.push_back(parse_refresh(m));
  return modes;
}

struct BenchArgs {
  BenchOptions opts;
  std::string rooms, modes = "token,object,once", json;
  bool quick = false, no_cache = false;
};

COFS_COMMAND(
    "bench", "Sampling and training speed, peak memory and GEMM rate in one run",
    [](CLI::App& app) {
      auto a = std::make_shared<BenchArgs>();
      app.add_option("--model", a->opts.model_path,
                     "checkpoint (default: random weights, paper configuration)");
      app.add_option(
          "--network-config", a->opts.network_config,
          "YAML whose network section replaces the paper configuration (random weights)");
      app.add_option(
          "--rooms", a->rooms,
          "room types and object counts, e.g. 'bedroom:5,8,12;livingroom:12,21' (the default)");
      app.add_option("--refresh", a->modes, "refresh modes, comma-separated")
          ->capture_default_str();
      app.add_option("--repeats", a->opts.latency_repeats,
                     "batch-1 runs per configuration (median; 0 = none)")
          ->capture_default_str();
      app.add_option("--batch", a->opts.throughput_batch, "throughput batch (0 = none)")
          ->capture_default_str();
      app.add_option("--train-batch", a->opts.train_batch, "training batch (0 = no training runs)")
          ->capture_default_str();
      app.add_option("--train-k", a->opts.train_k, "objects per training room")
          ->capture_default_str();
      app.add_option("--train-steps", a->opts.train_steps, "timed optimizer steps")
          ->capture_default_str();
      app.add_option("--train-workers", a->opts.train_workers,
                     "threads splitting a training step's rows (training.workers), "
                     "comma-separated: one training row each")
          ->delimiter(',')
          ->capture_default_str();
      app.add_option("--panels", a->opts.panels,
                     "weight panels of the linear layers, comma-separated, one set of sampling "
                     "rows each: auto (binary16 where the weights are exact halves), float, "
                     "half (weights rounded to binary16 first, as strip --half), int8 (8-bit rows, "
                     "as --int8)")
          ->delimiter(',')
          ->capture_default_str();
      app.add_option("--seed", a->opts.seed, "seed of the weights and the sampler")
          ->check(cofs::cli::non_negative())
          ->capture_default_str();
      app.add_flag("--quick", a->quick,
                   "short version: bedroom k = 8, batch 8, one repeat, one training step");
      app.add_flag("--no-cache", a->no_cache, "sample without the decoder cache");
      app.add_flag("--compare", a->opts.compare_uncached,
                   "run every sampling configuration with and without the cache");
      app.add_option("--json", a->json, "write the results as JSON to this file");
      return [a]() {
        BenchOptions o = a->opts;
        if (a->quick) o.make_quick();
        if (!a->rooms.empty()) o.rooms = parse_rooms(a->rooms);
        o.modes = parse_modes(a->modes);
        o.use_cache = !a->no_cache;
        const nlohmann::json r = run_bench(o, &std::cerr);
        std::cout << bench_table(r);
        if (!a->json.empty()) write_file_atomic(a->json, r.dump(2) + "\n");
        return 0;
      };
    });

}  // namespace
