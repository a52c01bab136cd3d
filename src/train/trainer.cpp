#include "runtime/device.h"
#include "train/trainer.h"

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cmath>
#include <fstream>
#include <numeric>
#include <random>

#include "core/error.h"
#include "core/file_io.h"
#include "core/progress.h"
#include "data/dataset.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "model/tokenizer.h"
#include "eval/metrics.h"
#include "sample/sampler.h"
#include "train/batch.h"
#include "train/plot.h"

namespace cofs {

namespace {

using Json = nlohmann::json;
namespace fs = std::filesystem;

std::atomic<bool> g_stop{false};

extern "C" void on_stop_signal(int) { g_stop.store(true); }

struct SignalScope {
  using Handler = void (*)(int);
  Handler old_int, old_term;
  SignalScope() {
    g_stop.store(false);
    old_int = std::signal(SIGINT, on_stop_signal);
    old_term = std::signal(SIGTERM, on_stop_signal);
  }
  ~SignalScope() {
    std::signal(SIGINT, old_int);
    std::signal(SIGTERM, old_term);
  }
};

std::vector<Layout> load_rooms(const Dataset& ds, int max_objects, const std::string& what, bool quiet) {
  std::vector<Layout> rooms;
  rooms.reserve(ds.size());
  Progress progress("load " + what, static_cast<int64_t>(ds.size()));
  size_t dropped = 0;
  for (size_t i = 0; i < ds.size(); ++i) {
    Layout l = ds.load(i);
    if (static_cast<int>(l.objects.size()) > max_objects) {
      ++dropped;
    } else {
      rooms.push_back(std::move(l));
    }
    if (!quiet) progress.update();
  }
  if (!quiet) progress.finish();
  if (dropped > 0) {
    spdlog::warn("{}: skipped {} room(s) with more than {} objects", what, dropped, max_objects);
  }
  return rooms;
}

// Initialises `model` from another checkpoint: every tensor whose name and shape match is
// copied; the class-dependent ones (class embedding, class head) are re-initialised from
// N(0, 0.01) unless both models have the same class list (the supplement's transfer).
void transfer_from(CofsModel& model, const fs::path& path, const std::vector<std::string>& object_types) {
  LoadedModel src = load_checkpoint(path, torch::kCPU);
  const bool same_classes = src.meta.object_types == object_types;
  auto src_tensors = src.model->named_parameters();
  for (const auto& b : src.model->named_buffers()) src_tensors.insert(b.key(), b.value());
  torch::NoGradGuard no_grad;
  int copied = 0, reinit = 0, kept = 0;
  auto visit = [&](const std::string& name, torch::Tensor& dst) {
    const torch::Tensor* s = src_tensors.find(name);
    if (is_class_dependent_parameter(name) && !same_classes) {
      dst.normal_(0.0, 0.01);
      ++reinit;
    } else if (s != nullptr && s->sizes() == dst.sizes()) {
      dst.copy_(s->to(dst.device(), dst.dtype()));
      ++copied;
    } else if (s != nullptr && s->dim() == 2 && dst.dim() == 2 && s->size(1) == dst.size(1) &&
               (name.rfind("object_embedding.", 0) == 0 || name.rfind("position_embedding.", 0) == 0)) {
      // Another max_objects: the rows both models have (the first objects / positions).
      const int64_t rows = std::min(s->size(0), dst.size(0));
      dst.narrow(0, 0, rows).copy_(s->narrow(0, 0, rows).to(dst.device(), dst.dtype()));
      ++copied;
      spdlog::info("init-from: '{}' copied its first {} rows", name, rows);
    } else {
      ++kept;
      spdlog::info("init-from: '{}' has no tensor of the same shape in {}: kept fresh", name, path.string());
    }
  };
  for (auto& p : model->named_parameters()) visit(p.key(), p.value());
  for (auto& b : model->named_buffers()) visit(b.key(), b.value());
  spdlog::info("init-from {}: copied {} tensors, re-initialised {} class-dependent, kept {} fresh",
               path.string(), copied, reinit, kept);
}

void append_line(const fs::path& path, const std::string& line) {
  std::ofstream out(path, std::ios::app);
  out << line << "\n";
}

// Keeps the log rows up to `step` (after a resume, rows past the checkpoint are redone).
void truncate_log(const fs::path& path, int64_t step) {
  std::ifstream in(path);
  if (!in) return;
  std::string kept, line;
  while (std::getline(in, line)) {
    try {
      if (Json::parse(line).value("step", int64_t{0}) <= step) kept += line + "\n";
    } catch (const std::exception&) {
    }
  }
  write_file_atomic(path, kept);
}

}  // namespace

void request_stop() { g_stop.store(true); }

TrainResult train_model(const TrainConfig& cfg_in, const TrainOptions& opts) {
  TrainConfig cfg = cfg_in;
  cfg.validate();
  if (cfg.dataset.empty()) throw InputError("no dataset: set data.dataset or pass --data DIR");
  if (opts.out_dir.empty()) throw InputError("no output folder (--out)");
  const torch::Device device = parse_device(opts.device);

  // Data.
  DatasetOptions dopt;
  dopt.splits = cfg.train_splits;
  const Dataset train_ds = Dataset::open(cfg.dataset, dopt);
  const DatasetStats& stats = train_ds.stats();
  std::string rt_name = stats.room_type;
  if (rt_name.empty() && train_ds.size() > 0) rt_name = train_ds.load(0).room_type;
  const RoomType* rt = nullptr;
  try {
    rt = &room_type(rt_name);
  } catch (const InputError&) {
    spdlog::warn("room type '{}' is not built in: using a 3.1 m window and the data's max count", rt_name);
  }
  int max_objects = cfg.max_objects > 0 ? cfg.max_objects : (rt ? rt->max_objects : 0);
  if (max_objects == 0) {
    for (size_t i = 0; i < stats.object_counts.size(); ++i) {
      if (stats.object_counts[i] > 0) max_objects = static_cast<int>(i);
    }
  }
  if (max_objects <= 0) throw InputError(cfg.dataset + ": cannot tell the maximum object count; set data.max_objects");
  std::vector<Layout> train_rooms = load_rooms(train_ds, max_objects, "train", opts.quiet);
  if (train_rooms.empty()) throw InputError(cfg.dataset + ": no training rooms");
  std::vector<Layout> val_rooms;
  if (!cfg.val_splits.empty()) {
    DatasetOptions vopt;
    vopt.splits = cfg.val_splits;
    try {
      val_rooms = load_rooms(Dataset::open(cfg.dataset, vopt), max_objects, "val", opts.quiet);
    } catch (const InputError& e) {
      spdlog::warn("no validation: {}", e.what());
    }
    if (cfg.val_max_rooms > 0 && static_cast<int>(val_rooms.size()) > cfg.val_max_rooms) {
      val_rooms.resize(static_cast<size_t>(cfg.val_max_rooms));
    }
  }

  ModelMeta meta;
  meta.config = cfg.network;
  meta.config.n_classes = stats.n_object_types();
  meta.config.max_objects = max_objects;
  meta.config.validate();
  meta.room_type = rt ? rt->name : rt_name;
  meta.object_types = stats.object_types;
  meta.bounds = cfg.augment_rotation == "none"
                    ? stats.bounds()
                    : rotation_safe_bounds(stats.bounds(), cfg.augment_rotation == "quarter");
  meta.room_side = rt ? rt->room_side : 3.1f;
  meta.object_counts.assign(static_cast<size_t>(max_objects) + 1, 0);
  for (const auto& r : train_rooms) meta.object_counts[r.objects.size()] += 1;
  meta.train_config = cfg.to_json();
  meta.command = opts.command;

  const Tokenizer tok = meta.tokenizer();
  // Validation scores the sequences the way training draws them (object order, rotation,
  // masking), fixed by the seed so that every validation sees the same ones.
  const std::vector<RoomTokens> val_tokens = encode_for_scoring(tok, val_rooms, cfg.augment_rotation, cfg.seed);

  // Model and optimizer.
  torch::manual_seed(seed_mix(cfg.seed, 0x1417));
  CofsModel model(meta.config);
  model->to(device);
  torch::optim::AdamW optimizer(model->parameters(),
                                torch::optim::AdamWOptions(cfg.lr).weight_decay(cfg.weight_decay));
  fs::create_directories(opts.out_dir);
  const fs::path last_path = opts.out_dir / "last.pt";
  const fs::path best_path = opts.out_dir / "best.pt";
  const fs::path log_path = opts.out_dir / "train_log.jsonl";
  int64_t step = 0;
  double best_val = INFINITY, last_val = 0;
  double best_implausible = INFINITY;  // implausibility() of best.pt, when sampling is on
  if (opts.resume && fs::exists(last_path)) {
    LoadedModel prev = load_checkpoint(last_path, device);
    if (prev.meta.config.to_json() != meta.config.to_json() || prev.meta.object_types != meta.object_types) {
      throw InputError(last_path.string() + ": its model config or classes differ from this run's; "
                       "resume with the same config and data");
    }
    {
      torch::NoGradGuard ng;
      auto src = prev.model->named_parameters();
      for (auto& p : model->named_parameters()) p.value().copy_(*src.find(p.key()));
      auto srcb = prev.model->named_buffers();
      for (auto& b : model->named_buffers()) b.value().copy_(*srcb.find(b.key()));
    }
    load_optimizer_state(last_path, optimizer);
    const Json st = Json::parse(prev.meta.train_state);
    step = st.value("step", int64_t{0});
    // null before the first validation; read as double (a float default would round it).
    best_val = st.contains("best_val_nll") && st["best_val_nll"].is_number() ? st["best_val_nll"].get<double>()
                                                                               : INFINITY;
    last_val = st.contains("val_nll") && st["val_nll"].is_number() ? st["val_nll"].get<double>() : 0.0;
    if (st.contains("best_implausibility") && st["best_implausibility"].is_number()) {
      best_implausible = st["best_implausibility"].get<double>();
    }
    truncate_log(log_path, step);
    spdlog::info("resumed from {} at step {}", last_path.string(), step);
  } else {
    if (opts.resume) spdlog::warn("--resume: no {} yet, starting from scratch", last_path.string());
    if (!cfg.init_from.empty()) transfer_from(model, cfg.init_from, meta.object_types);
    std::error_code ec;
    fs::remove(log_path, ec);
  }
  write_file_atomic(opts.out_dir / "config.yaml", cfg.to_yaml());
  if (!opts.command.empty()) write_file_atomic(opts.out_dir / "command.txt", opts.command + "\n");

  const int64_t n_train = static_cast<int64_t>(train_rooms.size());
  const int64_t bsz = std::min<int64_t>(cfg.batch_size, n_train);
  const int64_t steps_per_epoch = (n_train + bsz - 1) / bsz;
  const int64_t total_steps = cfg.max_steps > 0 ? cfg.max_steps : cfg.epochs * steps_per_epoch;
  spdlog::info("train: {} rooms, {} val rooms, {} parameters, batch {}, {} steps/epoch, {} steps",
               n_train, val_rooms.size(), count_parameters(*model), bsz, steps_per_epoch, total_steps);

  auto state_json = [&](int64_t s) {
    Json st;
    st["step"] = s;
    st["epoch"] = s / steps_per_epoch;
    st["best_val_nll"] = std::isfinite(best_val) ? Json(best_val) : Json(nullptr);
    st["val_nll"] = last_val;
    st["best_implausibility"] = std::isfinite(best_implausible) ? Json(best_implausible) : Json(nullptr);
    return st.dump();
  };
  auto save = [&](const fs::path& p, int64_t s, bool with_optimizer) {
    meta.train_state = state_json(s);
    save_checkpoint(p, model, meta, with_optimizer ? &optimizer : nullptr);
  };
  auto validate = [&]() -> NllBreakdown {
    return teacher_forced_nll(model, val_tokens, {cfg.mask_min, cfg.mask_max}, cfg.seed,
                              static_cast<size_t>(cfg.val_batch_size), device);
  };

  // Layouts sampled on the first validation floors (their object counts, no guard):
  // how plausible the model's rooms are, which the NLL alone does not tell.
  const bool sample_val = cfg.val_sample_rooms > 0 && !val_rooms.empty();
  auto sample_plausibility = [&]() -> PhysicalStats {
    torch::NoGradGuard ng;
    LoadedModel lm{meta, model};
    Sampler sampler(lm, device);
    SamplingConfig sc;
    sc.refresh = parse_refresh(cfg.val_sample_refresh);
    sc.max_retries = 0;
    std::vector<Layout> generated;
    const size_t n = std::min(val_rooms.size(), static_cast<size_t>(cfg.val_sample_rooms));
    for (size_t start = 0; start < n; start += 32) {
      std::vector<SampleRequest> requests;
      for (size_t i = start; i < std::min(n, start + 32); ++i) {
        SampleRequest r;
        r.floor = val_rooms[i].floor;
        r.n_objects = std::max<int>(1, static_cast<int>(val_rooms[i].objects.size()));
        requests.push_back(std::move(r));
      }
      sc.seed = seed_mix(cfg.seed, 0x5a3e, start);
      for (auto& l : sampler.sample(requests, sc)) generated.push_back(std::move(l));
    }
    model->train();
    return physical_stats(generated);
  };

  SignalScope signals;
  Progress progress("train", total_steps);
  TrainResult result;
  model->train();
  double window_loss = 0;
  NllBreakdown window_parts;
  int64_t window_steps = 0, samples_done = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto window_t0 = t0;
  int64_t steps_this_run = 0;
  std::vector<int64_t> perm;
  std::vector<std::pair<int64_t, int64_t>> batch_ranges;  // [lo, hi) into perm per batch
  int64_t perm_epoch = -1;
  std::vector<RoomTokens> batch_tokens;
  while (step < total_steps) {
    if (g_stop.load() || (opts.stop_after_steps > 0 && steps_this_run >= opts.stop_after_steps)) {
      result.interrupted = true;
      break;
    }
    const int64_t epoch = step / steps_per_epoch;
    if (epoch != perm_epoch) {
      perm.resize(static_cast<size_t>(n_train));
      std::iota(perm.begin(), perm.end(), 0);
      std::mt19937_64 prng(seed_mix(cfg.seed, 0xe90c, static_cast<uint64_t>(epoch)));
      std::shuffle(perm.begin(), perm.end(), prng);
      // Length bucketing: within chunks of 16 batches, rooms of similar object counts
      // share a batch (less padding), then the batches of the epoch are shuffled.
      const int64_t chunk = 16 * bsz;
      for (int64_t c0 = 0; c0 < n_train; c0 += chunk) {
        auto first = perm.begin() + c0, last = perm.begin() + std::min(n_train, c0 + chunk);
        std::stable_sort(first, last, [&](int64_t a, int64_t b) {
          return train_rooms[static_cast<size_t>(a)].objects.size() < train_rooms[static_cast<size_t>(b)].objects.size();
        });
      }
      std::vector<int64_t> order(static_cast<size_t>(steps_per_epoch));
      std::iota(order.begin(), order.end(), 0);
      std::shuffle(order.begin(), order.end(), prng);
      std::vector<int64_t> bucketed;
      bucketed.reserve(perm.size());
      batch_ranges.clear();
      for (int64_t bi : order) {
        const int64_t start = static_cast<int64_t>(bucketed.size());
        for (int64_t i = bi * bsz; i < std::min(n_train, (bi + 1) * bsz); ++i) bucketed.push_back(perm[static_cast<size_t>(i)]);
        batch_ranges.emplace_back(start, static_cast<int64_t>(bucketed.size()));
      }
      perm.swap(bucketed);
      perm_epoch = epoch;
    }
    const int64_t pos = step % steps_per_epoch;
    const int64_t lo = batch_ranges[static_cast<size_t>(pos)].first;
    const int64_t hi = batch_ranges[static_cast<size_t>(pos)].second;
    batch_tokens.clear();
    const double angle_bins = cfg.dequantize_angle_bins_at(step);
    for (int64_t i = lo; i < hi; ++i) {
      std::mt19937_64 rng(seed_mix(cfg.seed, static_cast<uint64_t>(step), static_cast<uint64_t>(i - lo)));
      const Layout& room = train_rooms[static_cast<size_t>(perm[static_cast<size_t>(i)])];
      const double angle = draw_rotation(cfg.augment_rotation, rng);
      std::vector<int> order(room.objects.size());
      std::iota(order.begin(), order.end(), 0);
      std::shuffle(order.begin(), order.end(), rng);
      batch_tokens.push_back(tok.encode(room, angle, order));
      dequantize(batch_tokens.back(), cfg.dequantize_bins, angle_bins, rng);
    }
    std::vector<const RoomTokens*> ptrs;
    for (const auto& t : batch_tokens) ptrs.push_back(&t);
    std::mt19937_64 mrng(seed_mix(cfg.seed, static_cast<uint64_t>(step), 0x3a5c));
    ModelInput in = make_batch(ptrs, meta.config, {cfg.mask_min, cfg.mask_max}, mrng, device);
    torch::manual_seed(seed_mix(cfg.seed, static_cast<uint64_t>(step), 0xd20));

    const double lr = cfg.lr_at(step, total_steps);
    for (auto& group : optimizer.param_groups()) {
      static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
    }
    optimizer.zero_grad();
    TokenNll nll = model->token_nll(model->forward(in), in);
    auto loss = nll.sum() / nll.count();
    {
      torch::NoGradGuard ng;
      window_parts.add(nll);
    }
    loss.backward();
    const double grad_norm = torch::nn::utils::clip_grad_norm_(model->parameters(), cfg.grad_clip);
    optimizer.step();
    const double loss_v = loss.item<double>();
    if (!std::isfinite(loss_v)) {
      throw std::runtime_error("training diverged: loss is " + std::to_string(loss_v) + " at step " +
                               std::to_string(step) + " (last good checkpoint: " + last_path.string() + ")");
    }
    ++step;
    ++steps_this_run;
    window_loss += loss_v;
    ++window_steps;
    samples_done += hi - lo;

    const bool end_of_epoch = step % steps_per_epoch == 0;
    const bool do_val = cfg.val_every_steps > 0
                            ? step % cfg.val_every_steps == 0
                            : end_of_epoch && (step / steps_per_epoch) % cfg.val_every_epochs == 0;
    if (step % cfg.log_every == 0 || step == total_steps) {
      const auto now = std::chrono::steady_clock::now();
      const double dt = std::chrono::duration<double>(now - window_t0).count();
      Json row;
      row["step"] = step;
      row["epoch"] = static_cast<double>(step) / steps_per_epoch;
      row["train_loss"] = window_loss / window_steps;
      row["lr"] = lr;
      row["grad_norm"] = grad_norm;
      row["samples_per_s"] = dt > 0 ? window_steps * bsz / dt : 0.0;
      for (int g = 0; g < 4; ++g) row[std::string("train_") + NllBreakdown::group_name(g)] = window_parts.mean(g);
      append_line(log_path, row.dump());
      result.last_train_loss = window_loss / window_steps;
      window_loss = 0;
      window_parts = NllBreakdown();
      window_steps = 0;
      window_t0 = now;
    }
    if ((do_val || step == total_steps) && !val_tokens.empty()) {
      const NllBreakdown v = validate();
      last_val = v.per_token();
      Json row;
      row["step"] = step;
      row["epoch"] = static_cast<double>(step) / steps_per_epoch;
      row["val_nll"] = last_val;
      for (int g = 0; g < 4; ++g) row[std::string("val_") + NllBreakdown::group_name(g)] = v.mean(g);
      const int64_t val_index = cfg.val_every_steps > 0 ? step / cfg.val_every_steps
                                                        : step / steps_per_epoch / cfg.val_every_epochs;
      bool better = false;
      if (sample_val && (val_index % cfg.val_sample_every == 0 || step == total_steps)) {
        const PhysicalStats ps = sample_plausibility();
        const double imp = implausibility(ps);
        row["val_collision_rooms"] = ps.collision_scene_rate();
        row["val_outside_objects"] = ps.outside_object_rate();
        row["val_orientation"] = ps.orientation_rate();
        row["val_implausibility"] = imp;
        better = imp < best_implausible || (imp == best_implausible && last_val < best_val);
        if (better) best_implausible = imp;
      } else if (!sample_val) {
        better = last_val < best_val;
      }
      append_line(log_path, row.dump());
      if (last_val < best_val) best_val = last_val;
      if (better) save(best_path, step, false);
    }
    if (step % cfg.checkpoint_every == 0 || step == total_steps) save(last_path, step, true);
    if (!opts.quiet) {
      char info[96];
      std::snprintf(info, sizeof info, "loss %.3f val %.3f", loss_v, last_val);
      progress.set(step, info);
    }
  }
  if (!opts.quiet) progress.finish();
  save(last_path, step, true);
  if (!fs::exists(best_path)) save(best_path, step, false);  // no validation split
  try {
    plot_training_log(log_path, opts.out_dir / "train_curves.png");
  } catch (const std::exception& e) {
    spdlog::warn("could not plot the training curves: {}", e.what());
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.steps = step;
  result.epochs = static_cast<int>(step / steps_per_epoch);
  result.best_val_nll = std::isfinite(best_val) ? best_val : 0.0;
  result.last_val_nll = last_val;
  result.samples_per_s = elapsed > 0 ? samples_done / elapsed : 0.0;
  if (result.interrupted) spdlog::warn("stopped at step {}: {} written; continue with --resume", step, last_path.string());
  return result;
}

}  // namespace cofs
