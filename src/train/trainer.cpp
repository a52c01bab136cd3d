#include "train/trainer.h"
#include "runtime/device.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <fstream>
#include <numeric>
#include <random>

#include "core/error.h"
#include "core/file_io.h"
#include "core/progress.h"
#include "data/dataset.h"
#include "dist/communicator.h"
#include "eval/behaviour.h"
#include "eval/metrics.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "model/tokenizer.h"
#include "sample/sampler.h"
#include "train/batch.h"
#include "train/data_order.h"
#include "train/parallel_grad.h"
#include "train/plot.h"

namespace cofs {

namespace {

using Json = nlohmann::json;
namespace fs = std::filesystem;

std::atomic<bool> g_stop{false};

extern "C" void on_stop_signal(int) {
  g_stop.store(true);
}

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

// Initialises `model` from another checkpoint: every tensor whose name and shape match is
// copied; the class-dependent ones (class embedding, class head) are re-initialised from
// N(0, 0.01) unless both models have the same class list (the supplement's transfer).
void transfer_from(CofsModel& model, const fs::path& path,
                   const std::vector<std::string>& object_types) {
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
               (name.rfind("object_embedding.", 0) == 0 ||
                name.rfind("position_embedding.", 0) == 0)) {
      // Another max_objects: the rows both models have (the first objects / positions).
      const int64_t rows = std::min(s->size(0), dst.size(0));
      dst.narrow(0, 0, rows).copy_(s->narrow(0, 0, rows).to(dst.device(), dst.dtype()));
      ++copied;
      spdlog::info("init-from: '{}' copied its first {} rows", name, rows);
    } else {
      ++kept;
      spdlog::info("init-from: '{}' has no tensor of the same shape in {}: kept fresh", name,
                   path.string());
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

// Plain sums of a PhysicalStats, for reducing it across ranks.
constexpr int kPhysicalFields = 11;
void physical_to(const PhysicalStats& s, double* v) {
  const int64_t f[kPhysicalFields] = {s.scenes,
                                      s.floor_objects,
                                      s.objects,
                                      s.colliding_scenes,
                                      s.colliding_objects,
                                      s.colliding_pairs,
                                      s.outside_scenes,
                                      s.outside_objects,
                                      s.wall_objects,
                                      s.wall_objects_facing,
                                      s.wall_objects_back_at_wall};
  for (int i = 0; i < kPhysicalFields; ++i) v[i] = static_cast<double>(f[i]);
}
PhysicalStats physical_from(const double* v) {
  auto n = [&](int i) { return static_cast<int64_t>(std::llround(v[i])); };
  PhysicalStats s;
  s.scenes = n(0), s.floor_objects = n(1), s.objects = n(2), s.colliding_scenes = n(3),
  s.colliding_objects = n(4);
  s.colliding_pairs = n(5), s.outside_scenes = n(6), s.outside_objects = n(7),
  s.wall_objects = n(8);
  s.wall_objects_facing = n(9), s.wall_objects_back_at_wall = n(10);
  return s;
}

void reduce(Communicator& comm, NllBreakdown& b) {
  double v[8];
  for (int g = 0; g < 4; ++g) v[g] = b.sum[g], v[4 + g] = b.count[g];
  comm.all_reduce_sum(v, 8);
  for (int g = 0; g < 4; ++g) b.sum[g] = v[g], b.count[g] = v[4 + g];
}

// One training run, part by part; see trainer.h.
class Trainer {
 public:
  Trainer(const TrainConfig& cfg, const TrainOptions& opts, Communicator& comm)
      : cfg_(cfg), opts_(opts), comm_(comm), device_(parse_device(opts.device)) {
    cfg_.validate();
    if (cfg_.dataset.empty()) throw InputError("no dataset: set data.dataset or pass --data DIR");
    if (opts_.out_dir.empty()) throw InputError("no output folder (--out)");
    if (cfg_.batch_size < comm_.world_size()) {
      throw InputError("training.batch_size " + std::to_string(cfg_.batch_size) +
                       " is smaller than the " + std::to_string(comm_.world_size()) +
                       " processes: each needs at least one room a step");
    }
    last_path_ = opts_.out_dir / "last.pt";
    best_path_ = opts_.out_dir / "best.pt";
    log_path_ = opts_.out_dir / "train_log.jsonl";
    load_data();
    build_model();
    resume_or_initialise();
  }

  TrainResult run();

 private:
  // Set-up.
  void load_data();
  void build_model();
  void resume_or_initialise();
  // The step.
  // The step's global batch and this rank's rows [a, b) of it.
  struct StepBatch {
    ModelInput global, local;
    int64_t a = 0, b = 0;
  };
  StepBatch batch_for_step(int64_t step);
  double train_step(const StepBatch& batch, double lr, double* grad_norm);
  // The step's gradient into the parameters' .grad (summed over the ranks); returns the
  // mean token NLL. boundary: this rank's rows of the global batch's floor feature.
  double backward(const ModelInput& in, const torch::Tensor& boundary);
  double backward_parallel(const ModelInput& in, const torch::Tensor& boundary);  // workers > 1
  void sync_gradients();
  // The moving average of the weights (training.ema_decay > 0).
  void update_ema();
  // The weights validation scores and best.pt holds: the average, or the live weights.
  CofsModel& scored() { return ema_ ? ema_ : model_; }
  // Validation.
  NllBreakdown validation_nll(CofsModel& model);
  PhysicalStats sample_plausibility();
  void validate(int64_t step);
  // Output (rank 0).
  std::string state_json(int64_t step) const;
  void save(const fs::path& path, int64_t step, bool with_optimizer);
  void log_row(const Json& row) const {
    if (comm_.is_main()) append_line(log_path_, row.dump());
  }
  bool show_progress() const { return !opts_.quiet && comm_.is_main(); }

  TrainConfig cfg_;
  TrainOptions opts_;
  Communicator& comm_;
  torch::Device device_;
  fs::path last_path_, best_path_, log_path_;

  std::vector<Layout> train_rooms_, val_rooms_;
  ModelMeta meta_;
  std::unique_ptr<Tokenizer> tok_;  // meta_'s, built once
  std::vector<RoomTokens> val_tokens_;
  std::unique_ptr<EpochOrder> order_;
  CofsModel model_{nullptr};
  CofsModel ema_{nullptr};  // training.ema_decay > 0: the average of model_'s weights
  std::unique_ptr<torch::optim::AdamW> optimizer_;
  std::unique_ptr<ParallelGradient> parallel_;  // training.workers > 1

  int64_t step_ = 0, total_steps_ = 0;
  double best_val_ = INFINITY, last_val_ = 0;
  double best_implausible_ = INFINITY;  // implausibility() of best.pt, when sampling is on
  NllBreakdown window_parts_;           // per-group NLL since the last log row
};

void Trainer::load_data() {
  DatasetOptions dopt;
  dopt.splits = cfg_.train_splits;
  const Dataset train_ds = Dataset::open(cfg_.dataset, dopt);
  const DatasetStats& stats = train_ds.stats();
  std::string rt_name = stats.room_type;
  if (rt_name.empty() && train_ds.size() > 0) rt_name = train_ds.load(0).room_type;
  const RoomType* rt = nullptr;
  try {
    rt = &room_type(rt_name);
  } catch (const InputError&) {
    spdlog::warn("room type '{}' is not built in: using a 3.1 m window and the data's max count",
                 rt_name);
  }
  int max_objects = cfg_.max_objects > 0 ? cfg_.max_objects : (rt ? rt->max_objects : 0);
  if (max_objects == 0) {
    for (size_t i = 0; i < stats.object_counts.size(); ++i) {
      if (stats.object_counts[i] > 0) max_objects = static_cast<int>(i);
    }
  }
  if (max_objects <= 0)
    throw InputError(cfg_.dataset + ": cannot tell the maximum object count; set data.max_objects");
  const bool quiet = !show_progress();
  train_rooms_ = train_ds.load_all(max_objects, "train", quiet);
  if (train_rooms_.empty()) throw InputError(cfg_.dataset + ": no training rooms");
  if (!cfg_.val_splits.empty()) {
    DatasetOptions vopt;
    vopt.splits = cfg_.val_splits;
    try {
      val_rooms_ = Dataset::open(cfg_.dataset, vopt).load_all(max_objects, "val", quiet);
    } catch (const InputError& e) {
      spdlog::warn("no validation: {}", e.what());
    }
    if (cfg_.val_max_rooms > 0 && static_cast<int>(val_rooms_.size()) > cfg_.val_max_rooms) {
      val_rooms_.resize(static_cast<size_t>(cfg_.val_max_rooms));
    }
  }

  meta_.config = cfg_.network;
  meta_.config.n_classes = stats.n_object_types();
  meta_.config.max_objects = max_objects;
  meta_.room_type = rt ? rt->name : rt_name;
  meta_.object_types = stats.object_types;
  meta_.bounds = cfg_.augment_rotation == "none"
                     ? stats.bounds()
                     : rotation_safe_bounds(stats.bounds(), cfg_.augment_rotation == "quarter");
  meta_.room_side = rt ? rt->room_side : 3.1f;
  // The occupancy input's frame is the tokenizer's (written here, so it travels inside
  // the checkpoint).
  if (meta_.config.occupancy) meta_.config.occupancy_frame = meta_.tokenizer().occupancy_frame();
  // The "class" footprint fit's sizes: a small footprint of each class, by default the 5th
  // percentile of the training rooms' half sizes (they travel with the checkpoint).
  if (meta_.config.translation_fit && meta_.config.translation_fit_footprint == "class") {
    meta_.config.class_footprints = class_footprint_quantiles(
        train_rooms_, stats.object_types, meta_.config.class_footprint_quantile,
        meta_.config.class_footprint_quantile_z, meta_.config.class_footprint_quantile_by_class);
    meta_.config.class_overhead = overhead_classes(train_rooms_, stats.object_types, 1.0);
  }
  // The yaw fit's wall classes (angle_fit_walls "wall_standing"): beds and wall furniture.
  if (meta_.config.angle_fit && meta_.config.angle_fit_walls == "wall_standing")
    meta_.config.angle_fit_wall_classes = wall_standing_flags(stats.object_types);
  meta_.config.validate();
  meta_.object_counts.assign(static_cast<size_t>(max_objects) + 1, 0);
  for (const auto& r : train_rooms_) meta_.object_counts[r.objects.size()] += 1;
  meta_.train_config = cfg_.to_json();
  meta_.command = opts_.command;

  // Validation scores the sequences the way training draws them (object order, rotation,
  // masking), fixed by the seed so that every validation sees the same ones.
  tok_ = std::make_unique<Tokenizer>(meta_.tokenizer());
  val_tokens_ = encode_for_scoring(*tok_, val_rooms_, cfg_.augment_rotation, cfg_.seed);

  std::vector<int> counts;
  counts.reserve(train_rooms_.size());
  for (const auto& r : train_rooms_) counts.push_back(static_cast<int>(r.objects.size()));
  order_ = std::make_unique<EpochOrder>(std::move(counts), cfg_.batch_size, cfg_.seed);
  total_steps_ = cfg_.max_steps > 0 ? cfg_.max_steps : cfg_.epochs * order_->steps_per_epoch();
}

void Trainer::build_model() {
  torch::manual_seed(seed_mix(cfg_.seed, 0x1417));
  model_ = CofsModel(meta_.config);
  model_->to(device_);
  optimizer_ = std::make_unique<torch::optim::AdamW>(
      model_->parameters(), torch::optim::AdamWOptions(cfg_.lr).weight_decay(cfg_.weight_decay));
  if (cfg_.workers > 1) {
    if (!device_.is_cpu()) {
      throw InputError("training.workers " + std::to_string(cfg_.workers) +
                       " splits a step over CPU threads; on " + device_.str() + " use 1");
    }
    parallel_ = std::make_unique<ParallelGradient>(model_, cfg_.workers);
  }
  if (cfg_.ema_decay > 0) {
    ema_ = CofsModel(meta_.config);
    ema_->to(device_);
    ema_->eval();
    for (auto& p : ema_->parameters()) p.requires_grad_(false);
  }
}

// Copies every parameter and buffer of `src` into `dst` (same config).
void copy_weights(CofsModel& dst, CofsModel& src) {
  torch::NoGradGuard ng;
  auto ps = src->named_parameters();
  for (auto& p : dst->named_parameters()) p.value().copy_(*ps.find(p.key()));
  auto bs = src->named_buffers();
  for (auto& b : dst->named_buffers()) b.value().copy_(*bs.find(b.key()));
}

void Trainer::update_ema() {
  torch::NoGradGuard ng;
  const double s = static_cast<double>(step_);
  const double d = std::min(cfg_.ema_decay, (1.0 + s) / (10.0 + s));
  auto live = model_->parameters();
  auto avg = ema_->parameters();
  for (size_t i = 0; i < avg.size(); ++i) avg[i].mul_(d).add_(live[i], 1.0 - d);
  // BatchNorm's running statistics are already averages: the live ones.
  auto lb = model_->buffers();
  auto ab = ema_->buffers();
  for (size_t i = 0; i < ab.size(); ++i) ab[i].copy_(lb[i]);
}

void Trainer::resume_or_initialise() {
  if (comm_.is_main()) fs::create_directories(opts_.out_dir);
  const bool resumed = opts_.resume && fs::exists(last_path_);
  if (resumed) {
    // Every rank reads last.pt (the run folder is on a disk they share).
    LoadedModel prev = load_checkpoint(last_path_, device_);
    if (prev.meta.config.to_json() != meta_.config.to_json() ||
        prev.meta.object_types != meta_.object_types) {
      throw InputError(last_path_.string() +
                       ": its model config or classes differ from this run's; "
                       "resume with the same config and data");
    }
    // "model/" holds the average when the run had one, "live/" the optimizer's weights.
    copy_weights(model_, prev.model);
    if (ema_) copy_weights(ema_, prev.model);
    load_live_weights(last_path_, model_);
    load_optimizer_state(last_path_, *optimizer_);
    const Json st = Json::parse(prev.meta.train_state);
    step_ = st.value("step", int64_t{0});
    // null before the first validation; read as double (a float default would round it).
    best_val_ = st.contains("best_val_nll") && st["best_val_nll"].is_number()
                    ? st["best_val_nll"].get<double>()
                    : INFINITY;
    last_val_ =
        st.contains("val_nll") && st["val_nll"].is_number() ? st["val_nll"].get<double>() : 0.0;
    if (st.contains("best_implausibility") && st["best_implausibility"].is_number()) {
      best_implausible_ = st["best_implausibility"].get<double>();
    }
    if (comm_.is_main()) truncate_log(log_path_, step_);
    spdlog::info("resumed from {} at step {}", last_path_.string(), step_);
  } else {
    if (opts_.resume)
      spdlog::warn("--resume: no {} yet, starting from scratch", last_path_.string());
    if (!cfg_.init_from.empty()) transfer_from(model_, cfg_.init_from, meta_.object_types);
    std::error_code ec;
    if (comm_.is_main()) fs::remove(log_path_, ec);
  }
  // Every rank starts from rank 0's parameters.
  std::vector<torch::Tensor> tensors;
  for (auto& p : model_->parameters()) tensors.push_back(p);
  for (auto& b : model_->buffers()) tensors.push_back(b);
  comm_.broadcast(tensors, 0);
  if (ema_ && !resumed) copy_weights(ema_, model_);
  if (comm_.is_main()) {
    write_file_atomic(opts_.out_dir / "config.yaml", cfg_.to_yaml());
    if (!opts_.command.empty())
      write_file_atomic(opts_.out_dir / "command.txt", opts_.command + "\n");
  }
}

Trainer::StepBatch Trainer::batch_for_step(int64_t step) {
  const std::vector<int64_t> rooms = order_->batch(step);
  const double angle_bins = cfg_.dequantize_angle_bins_at(step);
  const Tokenizer& tok = *tok_;
  std::vector<RoomTokens> tokens;
  tokens.reserve(rooms.size());
  for (size_t i = 0; i < rooms.size(); ++i) {
    std::mt19937_64 rng(seed_mix(cfg_.seed, static_cast<uint64_t>(step), static_cast<uint64_t>(i)));
    const Layout& room = train_rooms_[static_cast<size_t>(rooms[i])];
    const double angle = draw_rotation(cfg_.augment_rotation, rng);
    tokens.push_back(tok.encode(room, angle, draw_object_order(room, cfg_.size_order_share, rng)));
    dequantize(tokens.back(), cfg_.dequantize_bins, angle_bins, rng);
  }
  std::vector<const RoomTokens*> ptrs;
  for (const auto& t : tokens) ptrs.push_back(&t);
  std::mt19937_64 mrng(seed_mix(cfg_.seed, static_cast<uint64_t>(step), 0x3a5c));
  StepBatch sb;
  sb.global = make_batch(ptrs, meta_.config, {cfg_.mask_min, cfg_.mask_max, cfg_.mask_prefix_share},
                         mrng, device_);
  std::tie(sb.a, sb.b) =
      shard_range(static_cast<int64_t>(rooms.size()), comm_.rank(), comm_.world_size());
  if (comm_.distributed()) sb.local = batch_rows(sb.global, sb.a, sb.b);
  return sb;
}

void Trainer::sync_gradients() {
  if (!comm_.distributed()) return;
  std::vector<torch::Tensor> grads;
  for (auto& p : model_->parameters()) {
    if (!p.grad().defined())
      p.mutable_grad() = torch::zeros_like(p);  // the same buckets on every rank
    grads.push_back(p.grad());
  }
  comm_.all_reduce_sum(grads);
}

double Trainer::train_step(const StepBatch& batch, double lr, double* grad_norm) {
  for (auto& group : optimizer_->param_groups()) {
    static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
  }
  optimizer_->zero_grad();
  const bool dist = comm_.distributed();
  const ModelInput& in = dist ? batch.local : batch.global;
  // Distributed: every rank runs g_psi over the whole global batch (BatchNorm statistics
  // and running averages as in one process; the ResNet is a small part of the step) and
  // keeps its rows; the ranks' gradients through it then sum to the one-process gradient.
  torch::Tensor boundary;  // (rows, D), undefined: computed from in.floor
  if (dist) {
    boundary = model_->boundary_feature(batch.global.floor).narrow(0, batch.a, batch.b - batch.a);
  }
  const double loss_v = parallel_ ? backward_parallel(in, boundary) : backward(in, boundary);
  *grad_norm = torch::nn::utils::clip_grad_norm_(model_->parameters(), cfg_.grad_clip);
  optimizer_->step();
  if (ema_) update_ema();
  return loss_v;
}

double Trainer::backward(const ModelInput& in, const torch::Tensor& boundary) {
  ModelOutput out = boundary.defined() ? model_->forward(in, boundary) : model_->forward(in);
  TokenNll nll = model_->token_nll(out, in);
  torch::Tensor loss;
  double loss_v = 0;
  if (!comm_.distributed()) {
    loss = nll.sum() / nll.count();
    loss_v = loss.item<double>();
  } else {
    // This rank's sum over the global token count: the ranks' gradients add up to the
    // gradient of the global mean.
    auto sum = nll.sum();
    double v[2] = {sum.item<double>(), nll.count().item<double>()};
    comm_.all_reduce_sum(v, 2);
    loss = sum / v[1];
    loss_v = v[0] / v[1];
  }
  {
    torch::NoGradGuard ng;
    window_parts_.add(nll);
  }
  loss.backward();
  sync_gradients();
  return loss_v;
}

double Trainer::backward_parallel(const ModelInput& in, const torch::Tensor& boundary) {
  // The gradient of the rows' NLL sum over the workers, summed over the ranks, then divided
  // by the global token count.
  const std::vector<TokenNll> parts = parallel_->backward_sum(
      in, boundary, seed_mix(cfg_.seed, static_cast<uint64_t>(step_), 0xd21));
  double v[2] = {0, 0};
  {
    torch::NoGradGuard ng;
    for (const TokenNll& nll : parts) {
      v[0] += nll.sum().item<double>();
      v[1] += nll.count().item<double>();
      window_parts_.add(nll);
    }
  }
  comm_.all_reduce_sum(v, 2);
  sync_gradients();
  scale_gradients(*model_, 1.0 / v[1]);
  return v[0] / v[1];
}

NllBreakdown Trainer::validation_nll(CofsModel& model) {
  NllBreakdown v = teacher_forced_nll(
      model, val_tokens_, {cfg_.mask_min, cfg_.mask_max, cfg_.mask_prefix_share}, cfg_.seed,
      static_cast<size_t>(cfg_.val_batch_size), device_, comm_.rank(), comm_.world_size());
  reduce(comm_, v);
  return v;
}

// Layouts sampled on the first validation floors (their object counts, no guard): how
// plausible the model's rooms are, which the NLL alone does not tell. Chunks of 32 rooms,
// chunk c on rank c modulo the world size.
PhysicalStats Trainer::sample_plausibility() {
  torch::NoGradGuard ng;
  LoadedModel lm{meta_, scored()};
  Sampler sampler(lm, device_);
  SamplingConfig sc;
  sc.refresh = parse_refresh(cfg_.val_sample_refresh);
  sc.max_retries = 0;
  std::vector<Layout> generated;
  const size_t n = std::min(val_rooms_.size(), static_cast<size_t>(cfg_.val_sample_rooms));
  for (size_t start = 0, chunk = 0; start < n; start += 32, ++chunk) {
    if (static_cast<int>(chunk % static_cast<size_t>(comm_.world_size())) != comm_.rank()) continue;
    std::vector<SampleRequest> requests;
    for (size_t i = start; i < std::min(n, start + 32); ++i) {
      SampleRequest r;
      r.floor = val_rooms_[i].floor;
      r.n_objects = std::max<int>(1, static_cast<int>(val_rooms_[i].objects.size()));
      requests.push_back(std::move(r));
    }
    sc.seed = seed_mix(cfg_.seed, 0x5a3e, start);
    for (auto& l : sampler.sample(requests, sc)) generated.push_back(std::move(l));
  }
  model_->train();
  double v[kPhysicalFields];
  physical_to(physical_stats(generated), v);
  comm_.all_reduce_sum(v, kPhysicalFields);
  return physical_from(v);
}

void Trainer::validate(int64_t step) {
  const int64_t steps_per_epoch = order_->steps_per_epoch();
  const NllBreakdown v = validation_nll(scored());
  last_val_ = v.per_token();
  Json row;
  row["step"] = step;
  row["epoch"] = static_cast<double>(step) / steps_per_epoch;
  row["val_nll"] = last_val_;
  for (int g = 0; g < 4; ++g) row[std::string("val_") + NllBreakdown::group_name(g)] = v.mean(g);
  if (ema_) row["val_nll_live"] = validation_nll(model_).per_token();  // without the average
  const int64_t val_index = cfg_.val_every_steps > 0
                                ? step / cfg_.val_every_steps
                                : step / steps_per_epoch / cfg_.val_every_epochs;
  const bool sample_val = cfg_.val_sample_rooms > 0 && !val_rooms_.empty();
  bool better = false;
  if (sample_val && (val_index % cfg_.val_sample_every == 0 || step == total_steps_)) {
    const PhysicalStats ps = sample_plausibility();
    const double imp = implausibility(ps);
    row["val_collision_rooms"] = ps.collision_scene_rate();
    row["val_outside_objects"] = ps.outside_object_rate();
    row["val_orientation"] = ps.orientation_rate();
    row["val_back_at_wall"] = ps.back_at_wall_rate();
    row["val_implausibility"] = imp;
    if (comm_.is_main()) {
      // Whether the model finds an object on another one less likely than at a free spot
      // (behaviour.h; the raw collisions fall as this rises), on the same floors.
      torch::NoGradGuard ng;
      LoadedModel lm{meta_, scored()};
      const SamplingConfig sc;
      const size_t n = std::min(val_rooms_.size(), static_cast<size_t>(cfg_.val_sample_rooms));
      const std::vector<Layout> rooms(val_rooms_.begin(),
                                      val_rooms_.begin() + static_cast<std::ptrdiff_t>(n));
      const CollisionFlagStats f =
          collision_flagging(lm, rooms, sc.collision_area, sc.outside_margin, device_);
      row["val_collision_flagging"] = f.rate();
      row["val_collision_flagging_rooms"] = f.rooms;
      // Whether an object taken out and drawn again meets its relation again (a chair at
      // a table, a nightstand by the bed, a TV stand in a seat's view; behaviour.h).
      SamplingConfig pc;
      pc.refresh = Refresh::kObject;
      pc.seed = seed_mix(cfg_.seed, 0x91ace);  // the same draws at every validation
      for (Placement p : kPlacements) {
        const PlacementStats placed = relation_placement(lm, rooms, p, pc, device_);
        if (placed.rooms == 0) continue;
        row[std::string("val_place_") + placement_name(p)] = placed.rate();
        row[std::string("val_place_") + placement_name(p) + "_rooms"] = placed.rooms;
      }
      model_->train();
    }
    better = imp < best_implausible_ || (imp == best_implausible_ && last_val_ < best_val_);
    if (better) best_implausible_ = imp;
  } else if (!sample_val) {
    better = last_val_ < best_val_;
  }
  log_row(row);
  if (last_val_ < best_val_) best_val_ = last_val_;
  if (better) save(best_path_, step, false);
}

std::string Trainer::state_json(int64_t s) const {
  Json st;
  st["step"] = s;
  st["epoch"] = s / order_->steps_per_epoch();
  st["best_val_nll"] = std::isfinite(best_val_) ? Json(best_val_) : Json(nullptr);
  st["val_nll"] = last_val_;
  st["best_implausibility"] =
      std::isfinite(best_implausible_) ? Json(best_implausible_) : Json(nullptr);
  st["world_size"] = comm_.world_size();
  return st.dump();
}

void Trainer::save(const fs::path& path, int64_t s, bool with_optimizer) {
  if (!comm_.is_main()) return;
  meta_.train_state = state_json(s);
  if (ema_) {
    save_checkpoint(path, ema_, meta_, with_optimizer ? optimizer_.get() : nullptr, false,
                    with_optimizer ? &model_ : nullptr);
  } else {
    save_checkpoint(path, model_, meta_, with_optimizer ? optimizer_.get() : nullptr);
  }
}

TrainResult Trainer::run() {
  const int64_t steps_per_epoch = order_->steps_per_epoch();
  const int64_t bsz = order_->batch_size();
  spdlog::info("train: {} rooms, {} val rooms, {} parameters, batch {}, {} steps/epoch, {} steps{}",
               train_rooms_.size(), val_rooms_.size(), count_parameters(*model_), bsz,
               steps_per_epoch, total_steps_,
               comm_.distributed() ? ", " + std::to_string(comm_.world_size()) + " processes" : "");
  SignalScope signals;
  Progress progress("train", total_steps_, 10.0, step_);
  TrainResult result;
  model_->train();
  double window_loss = 0;
  int64_t window_steps = 0, samples_done = 0, steps_this_run = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto window_t0 = t0;
  while (step_ < total_steps_) {
    // Every rank stops at the same step when any was asked to.
    const bool stop_here =
        g_stop.load() || (opts_.stop_after_steps > 0 && steps_this_run >= opts_.stop_after_steps);
    if (comm_.any(stop_here)) {
      result.interrupted = true;
      break;
    }
    const StepBatch batch = batch_for_step(step_);
    const int64_t rows = batch.global.n_objects.size(0);
    torch::manual_seed(seed_mix(cfg_.seed, static_cast<uint64_t>(step_), 0xd20));
    const double lr = cfg_.lr_at(step_, total_steps_);
    double grad_norm = 0;
    const double loss_v = train_step(batch, lr, &grad_norm);
    if (!std::isfinite(loss_v)) {
      throw std::runtime_error("training diverged: loss is " + std::to_string(loss_v) +
                               " at step " + std::to_string(step_) +
                               " (last good checkpoint: " + last_path_.string() + ")");
    }
    ++step_;
    ++steps_this_run;
    window_loss += loss_v;
    ++window_steps;
    samples_done += rows;

    const bool end_of_epoch = step_ % steps_per_epoch == 0;
    const bool do_val =
        cfg_.val_every_steps > 0
            ? step_ % cfg_.val_every_steps == 0
            : end_of_epoch && (step_ / steps_per_epoch) % cfg_.val_every_epochs == 0;
    if (step_ % cfg_.log_every == 0 || step_ == total_steps_) {
      reduce(comm_, window_parts_);
      const auto now = std::chrono::steady_clock::now();
      const double dt = std::chrono::duration<double>(now - window_t0).count();
      Json row;
      row["step"] = step_;
      row["epoch"] = static_cast<double>(step_) / steps_per_epoch;
      row["train_loss"] = window_loss / window_steps;
      row["lr"] = lr;
      row["grad_norm"] = grad_norm;
      row["samples_per_s"] = dt > 0 ? window_steps * bsz / dt : 0.0;
      for (int g = 0; g < 4; ++g)
        row[std::string("train_") + NllBreakdown::group_name(g)] = window_parts_.mean(g);
      log_row(row);
      result.last_train_loss = window_loss / window_steps;
      window_loss = 0;
      window_parts_ = NllBreakdown();
      window_steps = 0;
      window_t0 = now;
    }
    if ((do_val || step_ == total_steps_) && !val_tokens_.empty()) validate(step_);
    if (step_ % cfg_.checkpoint_every == 0 || step_ == total_steps_) save(last_path_, step_, true);
    if (show_progress()) {
      char info[96];
      std::snprintf(info, sizeof info, "loss %.3f val %.3f", loss_v, last_val_);
      progress.set(step_, info);
    }
  }
  if (show_progress()) progress.finish();
  save(last_path_, step_, true);
  if (comm_.is_main()) {
    if (!fs::exists(best_path_)) save(best_path_, step_, false);  // no validation split
    try {
      plot_training_log(log_path_, opts_.out_dir / "train_curves.png");
    } catch (const std::exception& e) {
      spdlog::warn("could not plot the training curves: {}", e.what());
    }
  }
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result.steps = step_;
  result.epochs = static_cast<int>(step_ / steps_per_epoch);
  result.best_val_nll = std::isfinite(best_val_) ? best_val_ : 0.0;
  result.last_val_nll = last_val_;
  result.samples_per_s = elapsed > 0 ? samples_done / elapsed : 0.0;
  if (result.interrupted && comm_.is_main()) {
    spdlog::warn("stopped at step {}: {} written; continue with --resume", step_,
                 last_path_.string());
  }
  return result;
}

}  // namespace

void request_stop() {
  g_stop.store(true);
}

TrainResult train_model(const TrainConfig& cfg, const TrainOptions& opts, Communicator* comm) {
  Communicator single;
  Trainer trainer(cfg, opts, comm != nullptr ? *comm : single);
  return trainer.run();
}

}  // namespace cofs
