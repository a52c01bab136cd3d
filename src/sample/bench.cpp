// `cofs bench`: see bench.h. Every timing is wall clock (steady_clock) around one public
// call (Sampler::sample, one optimizer step, one torch::mm), after a warm-up run of the
// same model, so that first-call allocations are not counted.
#include "sample/bench.h"

#include <sys/resource.h>
#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "model/flops.h"
#include "model/packed_linear.h"
#include "runtime/runtime.h"
#include "train/batch.h"
#include "train/parallel_grad.h"
#include "train/train_config.h"

namespace cofs {

using Json = nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string fmt(const char* f, double x) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), f, x);
  return buf;
}

// The paper configuration of a room type: configs/<room>.yaml from the working directory
// or next to the executable (<exe>/../configs), "" when neither exists (then
// ModelConfig's defaults, which are the same network).
std::string paper_config_path(const std::string& room) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  std::vector<fs::path> candidates = {fs::path("configs") / (room + ".yaml")};
  if (!ec) candidates.push_back(exe.parent_path().parent_path() / "configs" / (room + ".yaml"));
  for (const auto& c : candidates) {
    if (fs::is_regular_file(c, ec)) return c.string();
  }
  return "";
}

// Random-weight model for a room type: the network section of `network_config` (empty:
// the paper configuration, see paper_config_path), with plausible bounds and a flat
// object-count histogram. `used` receives the YAML read ("" = ModelConfig defaults).
LoadedModel random_model(const RoomType& rt, const std::string& network_config, uint64_t seed,
                         std::string* used) {
  *used = network_config.empty() ? paper_config_path(rt.name) : network_config;
  ModelConfig c = used->empty() ? ModelConfig{} : TrainConfig::from_yaml_file(*used).network;
  c.n_classes = rt.n_object_types();
  c.max_objects = rt.max_objects;
  c.validate();
  torch::manual_seed(seed);
  LoadedModel m;
  m.model = CofsModel(c);
  m.model->eval();
  m.meta.config = c;
  m.meta.room_type = rt.name;
  m.meta.object_types = rt.object_types;
  const float e = rt.max_extent / 2;
  m.meta.bounds.lo = {-e, 0.0f, -e, 0.02f, 0.01f, 0.02f, -3.14159265f};
  m.meta.bounds.hi = {e, 3.2f, e, 1.6f, 1.4f, 1.6f, 3.14159265f};
  m.meta.room_side = rt.room_side;
  m.meta.object_counts.assign(static_cast<size_t>(rt.max_objects) + 1, 1);
  return m;
}

// Every floating parameter and buffer rounded to binary16 and back, in place: the weights
// a checkpoint from `cofs strip --half` holds.
void round_weights_to_half(CofsModel& model) {
  torch::NoGradGuard no_grad;
  for (auto& p : model->parameters()) {
    if (p.is_floating_point()) p.copy_(p.to(torch::kHalf).to(p.scalar_type()));
  }
  for (auto& b : model->buffers()) {
    if (b.is_floating_point()) b.copy_(b.to(torch::kHalf).to(b.scalar_type()));
  }
}

// The panels the layers packed between two counts: "binary16", "float", or "mixed (h of n
// binary16)".
std::string panels_packed(const PackCounts& before, const PackCounts& after) {
  const int64_t half = after.half - before.half, full = after.full - before.full;
  const int64_t int8 = after.int8 - before.int8;
  if (int8 > 0) {
    return int8 == int8 + half + full ? "int8"
                                      : "mixed (" + std::to_string(int8) + " of " +
                                            std::to_string(int8 + half + full) + " int8)";
  }
  if (half == 0 && full == 0) return "unchanged";
  if (full == 0) return "binary16";
  if (half == 0) return "float";
  return "mixed (" + std::to_string(half) + " of " + std::to_string(half + full) + " binary16)";
}

// A rectangular floor that fills most of the room type's window.
FloorPlan bench_floor(const RoomType& rt) {
  const double hx = 0.8 * rt.room_side, hz = 0.65 * rt.room_side;
  return FloorPlan::from_points({{-hx, -hz}, {hx, -hz}, {hx, hz}, {-hx, hz}});
}

Json gemm_rate(int64_t m, int64_t k, int64_t n, double min_seconds) {
  torch::NoGradGuard no_grad;
  auto a = torch::randn({m, k});  // (m, k)
  auto b = torch::randn({k, n});  // (k, n)
  auto c = torch::mm(a, b);       // warm-up, (m, n)
  int64_t calls = 0;
  const auto t0 = Clock::now();
  double s = 0;
  do {
    c = torch::mm(a, b);
    ++calls;
    s = seconds_since(t0);
  } while (s < min_seconds);
  const double gflops = 2.0 * static_cast<double>(m * k * n) * static_cast<double>(calls) / s / 1e9;
  return Json{{"m", m}, {"k", k}, {"n", n}, {"calls", calls}, {"gflop_per_s", gflops}};
}

struct SampleTiming {
  double seconds = 0;  // median over repeats, one sample() call
  double flops = 0;    // counted per sample() call (model/flops.h), mean over repeats
  SampleStats stats;
};

SampleTiming time_sampling(Sampler& sampler, const RoomType& rt, int k, int batch, Refresh mode,
                           bool cache, int repeats, uint64_t seed) {
  std::vector<SampleRequest> reqs(static_cast<size_t>(batch));
  for (auto& r : reqs) {
    r.floor = bench_floor(rt);
    r.n_objects = k;
  }
  SamplingConfig cfg;
  cfg.refresh = mode;
  cfg.seed = seed;
  cfg.use_cache = cache;
  std::vector<double> secs;
  SampleTiming t;
  const double flops0 = flops_counted();
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = Clock::now();
    sampler.sample(reqs, cfg, &t.stats);
    secs.push_back(seconds_since(t0));
  }
  t.seconds = median(secs);
  t.flops = repeats > 0 ? (flops_counted() - flops0) / repeats : 0;
  return t;
}

// Optimizer steps of the trainer's kind (AdamW, clipping at 30, teacher forcing, random
// masking) on random rooms of exactly k objects, the rows split over `workers` threads as
// the trainer splits them (ParallelGradient).
Json time_training(CofsModel& model, int batch, int k, int steps, int workers, uint64_t seed) {
  const ModelConfig& c = model->config();
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int64_t> cls(0, c.n_classes - 1);
  std::uniform_real_distribution<float> val(-1.0f, 1.0f);
  std::vector<RoomTokens> rooms(static_cast<size_t>(batch));
  for (auto& r : rooms) {
    for (int j = 0; j < k; ++j) r.cls.push_back(cls(rng));
    for (int j = 0; j < kNumAttrs * k; ++j) r.val.push_back(val(rng));
    r.floor.resize(static_cast<size_t>(c.mask_size * c.mask_size));
    for (size_t p = 0; p < r.floor.size(); ++p)
      r.floor[p] = (p / static_cast<size_t>(c.mask_size)) % 40 < 30 ? 1.0f : 0.0f;
  }
  std::vector<const RoomTokens*> ptrs;
  for (const auto& r : rooms) ptrs.push_back(&r);
  model->train();
  torch::optim::AdamW opt(model->parameters(), torch::optim::AdamWOptions(1e-4).weight_decay(1e-3));
  ParallelGradient parallel(model, workers);  // one worker: the plain step
  std::vector<double> secs;
  for (int s = 0; s <= steps; ++s) {  // step 0: warm-up
    const auto t0 = Clock::now();
    ModelInput in = make_batch(ptrs, c, {}, rng, torch::kCPU);
    opt.zero_grad();
    double count = 0;
    for (const TokenNll& nll : parallel.backward_sum(in, {}, seed + static_cast<uint64_t>(s)))
      count += nll.count().item<double>();
    scale_gradients(*model, 1.0 / count);
    torch::nn::utils::clip_grad_norm_(model->parameters(), 30.0);
    opt.step();
    if (s > 0) secs.push_back(seconds_since(t0));
  }
  model->eval();
  const double step_s = median(secs);
  return Json{{"batch", batch},           {"k", k},
              {"workers", workers},       {"steps", steps},
              {"step_ms", 1000 * step_s}, {"samples_per_s", batch / step_s}};
}

}  // namespace

double peak_rss_mib() {
  struct rusage u {};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // ru_maxrss: KiB on Linux
}

void BenchOptions::make_quick() {
  rooms = {{"bedroom", {8}}};
  latency_repeats = 1;
  throughput_batch = std::min(throughput_batch, 8);
  throughput_repeats = 1;
  train_steps = 1;
}

void BenchOptions::validate() const {
  if (rooms.empty()) throw InputError("bench: no rooms to sample");
  for (const auto& r : rooms) {
    const RoomType& rt = room_type(r.room_type);  // InputError for unknown names
    for (int k : r.counts) {
      if (k < 1 || k > rt.max_objects) {
        throw InputError("bench: " + r.room_type + " k = " + std::to_string(k) + " outside [1, " +
                         std::to_string(rt.max_objects) + "]");
      }
    }
  }
  if (modes.empty()) throw InputError("bench: no refresh modes");
  if (latency_repeats < 0 || throughput_repeats < 1)
    throw InputError("bench: repeats must be >= 1");
  if (throughput_batch < 0 || throughput_batch > 4096)
    throw InputError("bench: batch must be in [0, 4096]");
  if (train_batch < 0 || train_steps < 1 || train_k < 1)
    throw InputError("bench: bad training settings");
  if (train_batch > 0 && train_workers.empty()) throw InputError("bench: no training workers");
  if (panels.empty()) throw InputError("bench: no panel forms");
  for (const auto& p : panels) {
    if (p != "auto" && p != "float" && p != "half" && p != "int8")
      throw InputError("bench: panels '" + p + "' is not auto, float, half or int8");
  }
  for (const int w : train_workers) {
    if (w < 1 || w > 64)
      throw InputError("bench: training workers must be in [1, 64], got " + std::to_string(w));
  }
}

Json run_bench(const BenchOptions& opts, std::ostream* log) {
  opts.validate();
  auto say = [&](const std::string& line) {
    if (log != nullptr) *log << line << std::endl;
  };
  Json out;
  out["runtime"] = {{"torch_threads", torch::get_num_threads()},
                    {"blas", blas_library_path()},
                    {"malloc", malloc_name()},
                    {"hardware_threads", std::thread::hardware_concurrency()}};
  out["options"] = {
      {"model", opts.model_path.empty() ? "random (paper configuration)" : opts.model_path},
      {"latency_repeats", opts.latency_repeats},
      {"throughput_batch", opts.throughput_batch},
      {"use_cache", opts.use_cache},
      {"seed", opts.seed}};

  const double gemm_s = opts.latency_repeats <= 1 ? 0.2 : 0.5;
  out["gemm"] = Json::array();
  double best_gemm = 0;  // the fastest of the GEMMs below: what the sampler's rate is compared with
  for (auto [m, k, n] :
       {std::array<int64_t, 3>{1024, 1024, 1024}, std::array<int64_t, 3>{64 * 65, 256, 1024},
        std::array<int64_t, 3>{64, 256, 768}}) {
    Json g = gemm_rate(m, k, n, gemm_s);
    say("gemm " + std::to_string(m) + "x" + std::to_string(k) + "x" + std::to_string(n) + ": " +
        fmt("%.1f", g["gflop_per_s"].get<double>()) + " GFLOP/s");
    out["gemm"].push_back(g);
    best_gemm = std::max(best_gemm, g["gflop_per_s"].get<double>());
  }
  out["gemm_best_gflop_per_s"] = best_gemm;
  out["peak_rss_mb"]["start"] = peak_rss_mib();

  out["sampling"] = Json::array();
  std::vector<bool> cache_modes = {opts.use_cache};
  if (opts.compare_uncached && opts.use_cache) cache_modes.push_back(false);
  LoadedModel checkpoint;
  if (!opts.model_path.empty()) checkpoint = load_checkpoint(opts.model_path, torch::kCPU);
  Json models = Json::array();
  for (const BenchRoom& br : opts.rooms) {
    const RoomType& rt = room_type(br.room_type);
    LoadedModel fresh;
    LoadedModel* lm = &checkpoint;
    std::string network = opts.model_path;
    if (opts.model_path.empty()) {
      fresh = random_model(rt, opts.network_config, opts.seed, &network);
      lm = &fresh;
      if (network.empty()) network = "ModelConfig defaults (the paper configuration)";
    } else if (room_type(checkpoint.meta.room_type).name != rt.name) {
      say("skipping " + rt.name + ": the checkpoint is for " + checkpoint.meta.room_type);
      continue;
    }
    models.push_back({{"room_type", rt.name},
                      {"parameters", count_parameters(*lm->model)},
                      {"network_from", network},
                      {"config", Json::parse(lm->meta.config.to_json())}});
    Sampler sampler(*lm, torch::kCPU);
    const bool int8_before = packed_int8_enabled();
    for (const std::string& panels : opts.panels) {
      set_packed_half(panels != "float");
      set_packed_int8(panels == "int8");
      if (panels == "int8" && !packed_int8_enabled())
        throw InputError("bench: panels int8 needs a CPU with AVX2 and FMA");
      if (panels == "half") round_weights_to_half(lm->model);
      const PackCounts packs_before = packed_weight_counts();
      time_sampling(sampler, rt, std::min(3, lm->meta.config.max_objects), 1, Refresh::kOnce,
                    opts.use_cache, 1,
                    opts.seed);  // warm-up (and the packing of every layer's panels)
      const std::string panels_used = panels_packed(packs_before, packed_weight_counts());
      for (int k : br.counts) {
        if (k > lm->meta.config.max_objects) {
          say("skipping " + rt.name + " k = " + std::to_string(k) + ": the model handles at most " +
              std::to_string(lm->meta.config.max_objects));
          continue;
        }
        for (Refresh mode : opts.modes) {
          for (int batch : {1, opts.throughput_batch}) {
            if (batch == 0 || (batch == 1 && opts.latency_repeats == 0)) continue;
            const int repeats = batch == 1 ? opts.latency_repeats : opts.throughput_repeats;
            Json row = {{"room_type", rt.name}, {"k", k},           {"refresh", refresh_name(mode)},
                        {"batch", batch},       {"panels", panels}, {"panels_used", panels_used}};
            double cached_s = 0;
            for (bool cache : cache_modes) {
              const SampleTiming t =
                  time_sampling(sampler, rt, k, batch, mode, cache, repeats, opts.seed);
              Json r = row;
              r["use_cache"] = cache;
              r["repeats"] = repeats;
              r["seconds"] = t.seconds;
              r["ms_per_layout"] = 1000 * t.seconds / batch;
              r["layouts_per_s"] = batch / t.seconds;
              r["encoder_runs"] = t.stats.encoder_runs;
              r["decoder_runs"] = t.stats.decoder_runs;
              // Counted only where the kernels count (model/flops.h): the cached paths.
              if (cache && t.flops > 0) {
                r["gflop_per_layout"] = t.flops / batch / 1e9;
                r["gflop_per_s"] = t.flops / t.seconds / 1e9;
                if (best_gemm > 0) r["of_gemm_rate"] = t.flops / t.seconds / 1e9 / best_gemm;
              }
              if (cache) cached_s = t.seconds;
              if (!cache && cached_s > 0) r["cache_speedup"] = t.seconds / cached_s;
              say(rt.name + " k=" + std::to_string(k) + " " + refresh_name(mode) + " batch " +
                  std::to_string(batch) + (cache ? "" : " (no cache)") + ", " + panels_used +
                  " panels: " + fmt("%.1f", 1000 * t.seconds / batch) + " ms per layout, " +
                  fmt("%.2f", batch / t.seconds) + " layouts/s" +
                  (r.contains("gflop_per_s")
                       ? ", " + fmt("%.1f", r["gflop_per_s"].get<double>()) + " GFLOP/s (" +
                             fmt("%.0f", 100 * r.value("of_gemm_rate", 0.0)) + "% of the GEMM rate)"
                       : ""));
              out["sampling"].push_back(r);
            }
          }
        }
      }
    }
    set_packed_half(true);
    set_packed_int8(int8_before);
    out["peak_rss_mb"]["after_sampling_" + rt.name] = peak_rss_mib();
  }
  out["model"] = models;

  out["training"] = Json::array();
  if (opts.train_batch > 0) {
    const RoomType& rt = room_type(opts.model_path.empty() ? opts.rooms.front().room_type
                                                           : checkpoint.meta.room_type);
    LoadedModel fresh;
    LoadedModel* lm = &checkpoint;
    std::string network;
    if (opts.model_path.empty()) {
      fresh = random_model(rt, opts.network_config, opts.seed, &network);
      lm = &fresh;
    }
    const int k = std::min(opts.train_k, lm->meta.config.max_objects);
    for (const int workers : opts.train_workers) {
      Json t = time_training(lm->model, opts.train_batch, k, opts.train_steps, workers, opts.seed);
      t["room_type"] = rt.name;
      say("training " + rt.name + " batch " + std::to_string(opts.train_batch) +
          " k=" + std::to_string(k) + " workers " + std::to_string(workers) + ": " +
          fmt("%.2f", t["samples_per_s"].get<double>()) + " samples/s (" +
          fmt("%.0f", t["step_ms"].get<double>()) + " ms per step)");
      out["training"].push_back(t);
    }
    out["peak_rss_mb"]["after_training"] = peak_rss_mib();
  }
  out["peak_rss_mb"]["end"] = peak_rss_mib();
  return out;
}

std::string bench_table(const Json& r) {
  std::ostringstream os;
  char line[256];
  os << "runtime: " << r["runtime"]["torch_threads"].get<int>() << " torch thread(s), BLAS "
     << r["runtime"]["blas"].get<std::string>() << ", malloc "
     << r["runtime"].value("malloc", std::string("?")) << "\n";
  for (const auto& g : r["gemm"]) {
    std::snprintf(line, sizeof(line), "GEMM %lldx%lldx%lld: %.1f GFLOP/s\n",
                  static_cast<long long>(g["m"].get<int64_t>()),
                  static_cast<long long>(g["k"].get<int64_t>()),
                  static_cast<long long>(g["n"].get<int64_t>()), g["gflop_per_s"].get<double>());
    os << line;
  }
  for (const auto& m : r["model"]) {
    os << "model " << m["room_type"].get<std::string>() << ": " << m["parameters"].get<int64_t>()
       << " parameters (" << m["network_from"].get<std::string>() << ")\n";
  }
  std::snprintf(line, sizeof(line), "%-11s %3s %-7s %5s %-6s %-8s %12s %11s %8s %8s %8s %8s %6s\n",
                "room", "k", "refresh", "batch", "cache", "panels", "ms/layout", "layouts/s",
                "encoder", "decoder", "speedup", "GFLOP/s", "%GEMM");
  os << line;
  for (const auto& s : r["sampling"]) {
    const std::string speedup =
        s.contains("cache_speedup") ? fmt("%.2fx", s["cache_speedup"].get<double>()) : "";
    const std::string rate =
        s.contains("gflop_per_s") ? fmt("%.1f", s["gflop_per_s"].get<double>()) : "";
    const std::string of_gemm =
        s.contains("of_gemm_rate") ? fmt("%.0f%%", 100 * s["of_gemm_rate"].get<double>()) : "";
    // "binary16" / "float" / "mixed (...)": the first word fits the column.
    const std::string used = s.value("panels_used", std::string("?"));
    const std::string panels = used.substr(0, used.find(' '));
    std::snprintf(
        line, sizeof(line), "%-11s %3d %-7s %5d %-6s %-8s %12.1f %11.2f %8lld %8lld %8s %8s %6s\n",
        s["room_type"].get<std::string>().c_str(), s["k"].get<int>(),
        s["refresh"].get<std::string>().c_str(), s["batch"].get<int>(),
        s["use_cache"].get<bool>() ? "on" : "off", panels.c_str(), s["ms_per_layout"].get<double>(),
        s["layouts_per_s"].get<double>(), static_cast<long long>(s["encoder_runs"].get<int64_t>()),
        static_cast<long long>(s["decoder_runs"].get<int64_t>()), speedup.c_str(), rate.c_str(),
        of_gemm.c_str());
    os << line;
  }
  for (const auto& t : r["training"]) {
    std::snprintf(line, sizeof(line),
                  "training %s batch %d k=%d workers %d: %.2f samples/s (%.0f ms per step)\n",
                  t["room_type"].get<std::string>().c_str(), t["batch"].get<int>(),
                  t["k"].get<int>(), t.value("workers", 1), t["samples_per_s"].get<double>(),
                  t["step_ms"].get<double>());
    os << line;
  }
  os << "peak RSS:";
  for (const auto& [name, v] : r["peak_rss_mb"].items())
    os << " " << name << " " << fmt("%.0f", v.get<double>()) << " MiB;";
  os << "\n";
  return os.str();
}

}  // namespace cofs
