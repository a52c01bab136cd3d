// Reference parity (llm.c's central test): the C++ network against a plain PyTorch
// reference written independently from the paper, tests/reference/cofs_reference.py, run
// by Debian's /usr/bin/python3 (python3-torch). Each case builds a small CofsModel from a
// fixed seed, runs one training step on a fixed random batch (B = 3, different object
// counts with padding, masked tokens in C, values on the edge bins) and writes ONE npz:
// the config, every parameter and buffer by checkpoint key, the inputs, class logits,
// mixture parameters, per-token NLL, loss, every gradient, the BatchNorm buffers after
// the pass, the gradient norm and the parameters after clip + AdamW, eval-mode outputs
// (boundary feature, encoder memory, logits, mixture parameters), the mixture's bin
// probabilities, mode and seeded samples, and seeded Sampler runs (every refresh mode,
// cache on and off, temperatures, a condition with fixed tokens). The reference rebuilds
// the network from the stored config, recomputes everything and exits non-zero naming
// the first quantity out of tolerance; its max-abs-diff table is printed either way.
// Two cases: post-norm with cofs's value encoding, pre-norm with ATISS's. Skipped when
// /usr/bin/python3 or its torch is missing (scripts/setup.sh installs python3-torch).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/npz.h"
#include "layout/condition.h"
#include "layout/layout.h"
#include "model/checkpoint.h"
#include "model/cofs_model.h"
#include "model/mixture.h"
#include "sample/sampler.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

constexpr const char* kPython = "/usr/bin/python3";
constexpr double kLr = 1e-3, kWeightDecay = 1e-3, kGradClip = 0.25;  // clipping active (norm ~0.5)

bool reference_available() {
  if (!fs::exists(kPython)) return false;
  return std::system("/usr/bin/python3 -c 'import torch, numpy' >/dev/null 2>&1") == 0;
}

// Runs the reference's check on `npz`; returns its exit status, stdout + stderr in `output`.
int run_reference(const fs::path& npz, std::string* output) {
  const std::string cmd = std::string("OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 ") + kPython + " " +
                          COFS_SOURCE_DIR "/tests/reference/cofs_reference.py check '" +
                          npz.string() + "' 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return -1;
  char buf[4096];
  while (std::fgets(buf, sizeof(buf), pipe) != nullptr) output->append(buf);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

NpyArray to_npy(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kCPU).contiguous();
  const std::vector<int64_t> shape(c.sizes().begin(), c.sizes().end());
  const auto n = static_cast<size_t>(c.numel());
  if (c.scalar_type() == torch::kBool || c.scalar_type() == torch::kUInt8) {
    const torch::Tensor u = c.to(torch::kUInt8);
    return NpyArray::from_uint8(
        std::vector<uint8_t>(u.data_ptr<uint8_t>(), u.data_ptr<uint8_t>() + n), shape);
  }
  if (c.is_floating_point()) {
    const torch::Tensor f = c.to(torch::kFloat);
    return NpyArray::from_float(std::vector<float>(f.data_ptr<float>(), f.data_ptr<float>() + n),
                                shape);
  }
  const torch::Tensor l = c.to(torch::kLong);
  return NpyArray::from_int64(
      std::vector<int64_t>(l.data_ptr<int64_t>(), l.data_ptr<int64_t>() + n), shape);
}

// A tiny network: 1 encoder + 2 decoder layers, 2 heads, ResNet width 8.
ModelConfig parity_config(bool norm_first) {
  ModelConfig c;
  c.n_classes = 5;
  c.max_objects = 5;
  c.d_model = 32;
  c.value_encoding_dims = 32;
  c.n_heads = 2;
  c.d_ff = 48;
  c.n_encoder_layers = 1;
  c.n_decoder_layers = 2;
  c.n_mixtures = 4;
  c.head_hidden = 24;
  c.head_hidden2 = 16;
  c.resnet_width = 8;
  c.mask_size = 64;
  c.dropout = 0.0;  // deterministic training pass (train mode still: BatchNorm batch statistics)
  c.norm_first = norm_first;
  // Both branches of gamma: cofs's geometric ladder from pi / 2, and ATISS's.
  c.value_encoding_min_freq =
      norm_first ? kAtissMinFrequency : ModelConfig{}.value_encoding_min_freq;
  return c;
}

// B = 3 rooms of 5, 2 and 3 objects (K = 5); C masks ~35% of the tokens (values under
// MASK are random: the encoder must ignore them); a few values on the edge bins.
ModelInput parity_input(const ModelConfig& c) {
  const int64_t b = 3, k = c.max_objects, m = c.mask_size;
  ModelInput in;
  in.floor = (torch::rand({b, 1, m, m}) > 0.4).to(torch::kFloat);     // (B, 1, m, m)
  in.seq_cls = torch::randint(0, c.n_classes, {b, k}, torch::kLong);  // (B, K)
  in.seq_val = torch::rand({b, k, 7}) * 2 - 1;                        // (B, K, 7)
  in.seq_val.index_put_({0, 0, 0}, -1.0);
  in.seq_val.index_put_({0, 0, 1}, 1.0);
  in.seq_val.index_put_({0, 1, 2}, 0.9995);
  in.seq_val.index_put_({2, 0, 6}, -0.9995);
  in.cond_cls = torch::where(torch::rand({b, k}) < 0.35,
                             torch::full({b, k}, c.mask_token(), torch::kLong), in.seq_cls);
  in.cond_masked = torch::rand({b, k, 7}) < 0.35;  // (B, K, 7)
  in.cond_val =
      torch::where(in.cond_masked, torch::rand({b, k, 7}) * 2 - 1, in.seq_val);  // (B, K, 7)
  in.n_objects = torch::tensor(std::vector<int64_t>{5, 2, 3}, torch::kLong);     // (B)
  return in;
}

void put_input(Npz& z, const std::string& prefix, const ModelInput& in) {
  z[prefix + "floor"] = to_npy(in.floor);
  z[prefix + "cond_cls"] = to_npy(in.cond_cls);
  z[prefix + "cond_val"] = to_npy(in.cond_val);
  z[prefix + "cond_masked"] = to_npy(in.cond_masked);
  z[prefix + "seq_cls"] = to_npy(in.seq_cls);
  z[prefix + "seq_val"] = to_npy(in.seq_val);
  z[prefix + "n_objects"] = to_npy(in.n_objects);
}

void put_state(Npz& z, const std::string& param_prefix, const std::string& buffer_prefix,
               CofsModel& model) {
  for (const auto& p : model->named_parameters()) z[param_prefix + p.key()] = to_npy(p.value());
  if (!buffer_prefix.empty()) {
    for (const auto& b : model->named_buffers()) z[buffer_prefix + b.key()] = to_npy(b.value());
  }
}

struct SamplerRun {
  Refresh refresh;
  double temperature;
  uint64_t seed;
  bool use_cache;
  bool with_condition;
};

// Conditions of the conditional run: every first object complete (a step with nothing to
// sample draws nothing), then single fixed attributes.
std::vector<LayoutCondition> parity_conditions() {
  std::vector<LayoutCondition> conds(3);
  const float firsts[3][7] = {{0.5f, 0.4f, -1.0f, 0.9f, 0.5f, 1.0f, 0.2f},
                              {-1.5f, 0.0f, 1.2f, 0.3f, 0.3f, 0.3f, -1.4f},
                              {2.0f, 2.5f, 0.0f, 0.1f, 0.8f, 0.6f, 1.0f}};
  for (size_t i = 0; i < 3; ++i) {
    ObjectCondition o;
    o.label = "c" + std::to_string(i + 1);
    for (size_t a = 0; a < 7; ++a) o.values[a] = firsts[i][a];
    conds[i].objects.push_back(o);
  }
  ObjectCondition cls_only;
  cls_only.label = "c4";
  conds[0].objects.push_back(cls_only);
  ObjectCondition attrs;
  attrs.values[6] = 0.3f;  // yaw
  attrs.values[4] = 0.4f;  // half size y
  conds[1].objects.push_back(attrs);
  return conds;
}

void put_sampler_runs(Npz& z, CofsModel& model, const ModelConfig& c) {
  LoadedModel lm;
  lm.model = model;
  lm.meta.config = c;
  lm.meta.room_type = "bedroom";
  for (int i = 0; i < c.n_classes; ++i) lm.meta.object_types.push_back("c" + std::to_string(i));
  // Yaw within (-pi, pi): no wrap-around between the two sides.
  lm.meta.bounds.lo = {-2.5f, 0.0f, -2.5f, 0.05f, 0.05f, 0.05f, -1.5f};
  lm.meta.bounds.hi = {2.5f, 3.0f, 2.5f, 1.2f, 1.0f, 1.1f, 1.5f};
  lm.meta.room_side = 3.1f;
  lm.meta.object_counts.assign(static_cast<size_t>(c.max_objects) + 1, 1);
  Sampler sampler(lm, torch::kCPU);
  const Tokenizer& tok = sampler.tokenizer();

  const std::vector<FloorPlan> floors = {
      FloorPlan::from_points({{-2.5, -2.0}, {2.5, -2.0}, {2.5, 2.0}, {-2.5, 2.0}}),
      FloorPlan::from_points({{-1.5, -2.5}, {1.5, -2.5}, {1.5, 2.5}, {-1.5, 2.5}}),
      FloorPlan::from_points(
          {{-2.0, -2.0}, {2.0, -2.0}, {2.0, 0.0}, {0.0, 0.0}, {0.0, 2.0}, {-2.0, 2.0}})};
  const std::vector<int> counts = {4, 2, 3};
  const int64_t b = 3, k = 4, m = c.mask_size;
  std::vector<float> masks;
  for (const auto& f : floors) {
    const std::vector<float> mask = tok.encode_floor(f);
    masks.insert(masks.end(), mask.begin(), mask.end());
  }
  z["sampler/floor"] = NpyArray::from_float(masks, {b, 1, m, m});
  const AttrBounds& bounds = lm.meta.bounds;
  z["sampler/bounds_lo"] =
      NpyArray::from_float(std::vector<float>(bounds.lo.begin(), bounds.lo.end()), {7});
  z["sampler/bounds_hi"] =
      NpyArray::from_float(std::vector<float>(bounds.hi.begin(), bounds.hi.end()), {7});

  const std::vector<SamplerRun> runs = {{Refresh::kToken, 1.0, 11, true, false},
                                        {Refresh::kToken, 1.0, 11, false, false},
                                        {Refresh::kObject, 0.8, 12, true, false},
                                        {Refresh::kOnce, 1.3, 13, true, false},
                                        {Refresh::kToken, 1.0, 14, true, true}};
  const std::vector<LayoutCondition> conds = parity_conditions();
  for (size_t r = 0; r < runs.size(); ++r) {
    const SamplerRun& run = runs[r];
    std::vector<SampleRequest> reqs(static_cast<size_t>(b));
    std::vector<uint8_t> fixed(static_cast<size_t>(b * k * 8), 0);
    std::vector<int64_t> given_cls(static_cast<size_t>(b * k), 0);
    std::vector<float> given_val(static_cast<size_t>(b * k * 7), 0.0f);
    for (size_t i = 0; i < reqs.size(); ++i) {
      reqs[i].floor = floors[i];
      reqs[i].n_objects = counts[i];
      if (!run.with_condition) continue;
      reqs[i].condition = conds[i];
      for (size_t j = 0; j < conds[i].objects.size(); ++j) {
        const ObjectCondition& o = conds[i].objects[j];
        const size_t base = i * static_cast<size_t>(k) + j;
        if (o.label) {
          fixed[base * 8] = 1;
          given_cls[base] = tok.class_id(*o.label);
        }
        for (size_t a = 0; a < 7; ++a) {
          if (!o.values[a]) continue;
          fixed[base * 8 + 1 + a] = 1;
          given_val[base * 7 + a] = *o.values[a];
        }
      }
    }
    SamplingConfig sc;
    sc.refresh = run.refresh;
    sc.temperature = run.temperature;
    sc.seed = run.seed;
    sc.use_cache = run.use_cache;
    sc.max_retries = 0;  // the paper's raw sampler
    const std::vector<Layout> layouts = sampler.sample(reqs, sc);
    std::vector<int64_t> cls(static_cast<size_t>(b * k), 0);
    std::vector<float> val(static_cast<size_t>(b * k * 7), 0.0f);
    for (size_t i = 0; i < layouts.size(); ++i) {
      for (size_t j = 0; j < layouts[i].objects.size(); ++j) {
        const Object& o = layouts[i].objects[j];
        cls[i * static_cast<size_t>(k) + j] = tok.class_id(o.label);
        const auto v = attr_values(o);
        std::copy(v.begin(), v.end(),
                  val.begin() + static_cast<std::ptrdiff_t>((i * static_cast<size_t>(k) + j) * 7));
      }
    }
    const std::string p = "sampler/run" + std::to_string(r) + "/";
    const Json settings = {{"refresh", refresh_name(run.refresh)},
                           {"temperature", run.temperature},
                           {"seed", run.seed},
                           {"use_cache", run.use_cache},
                           {"counts", counts}};
    z[p + "settings_json"] = NpyArray::from_string(settings.dump());
    z[p + "fixed"] = NpyArray::from_uint8(fixed, {b, k, 8});
    z[p + "given_cls"] = NpyArray::from_int64(given_cls, {b, k});
    z[p + "given_val"] = NpyArray::from_float(given_val, {b, k, 7});
    z[p + "cls"] = NpyArray::from_int64(cls, {b, k});
    z[p + "val"] = NpyArray::from_float(val, {b, k, 7});
  }
}

// Builds the model from `seed`, runs the trainer's step and the eval / sampler parts, and
// writes everything the reference compares to `path`.
void write_parity_dump(const ModelConfig& c, uint64_t seed, const fs::path& path) {
  torch::manual_seed(seed);
  CofsModel model(c);
  if (c.object_summary) {  // zero-initialised: random weights make the comparison see it
    torch::NoGradGuard no_grad;
    model->object_summary->weight.normal_(0.0, 0.05);
    model->object_summary->bias.normal_(0.0, 0.05);
  }
  if (c.occupancy) {  // the same
    torch::NoGradGuard no_grad;
    model->occupancy->out->weight.normal_(0.0, 0.05);
    model->occupancy->out->bias.normal_(0.0, 0.05);
  }
  if (model->translation_grid && model->translation_grid->fit_gate) {  // zero-initialised too
    torch::NoGradGuard no_grad;
    model->translation_grid->fit_gate->weight.normal_(0.0, 0.05);
    model->translation_grid->fit_gate->bias.normal_(0.0, 0.05);
  }
  model->train();
  Npz z;
  z["config_json"] = NpyArray::from_string(c.to_json());
  z["train_json"] = NpyArray::from_string(
      Json{{"lr", kLr}, {"weight_decay", kWeightDecay}, {"grad_clip", kGradClip}}.dump());
  put_state(z, "param/", "buffer/", model);
  const ModelInput in = parity_input(c);
  put_input(z, "input/", in);

  // The training step as src/train/trainer.cpp takes it.
  torch::optim::AdamW optimizer(model->parameters(),
                                torch::optim::AdamWOptions(kLr).weight_decay(kWeightDecay));
  optimizer.zero_grad();
  const ModelOutput out = model->forward(in);
  const TokenNll nll = model->token_nll(out, in);
  const torch::Tensor loss = nll.sum() / nll.count();
  loss.backward();
  z["out/cls_logits"] = to_npy(out.cls_logits);
  z["out/mix_params"] = to_npy(out.mix_params);
  z["out/nll_cls"] = to_npy(nll.cls);
  z["out/nll_cont"] = to_npy(nll.cont);
  z["out/cls_valid"] = to_npy(nll.cls_valid);
  z["out/obj_valid"] = to_npy(nll.obj_valid);
  z["out/loss"] = to_npy(loss);
  for (const auto& p : model->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key() << " has no gradient";
    z["grad/" + p.key()] = to_npy(p.value().grad());
  }
  for (const auto& b : model->named_buffers()) z["buffer_after/" + b.key()] = to_npy(b.value());
  const double grad_norm = torch::nn::utils::clip_grad_norm_(model->parameters(), kGradClip);
  z["step/grad_norm"] = NpyArray::from_double({grad_norm}, {});
  optimizer.step();
  put_state(z, "param_after/", "", model);

  // Eval mode (BatchNorm running statistics) on the updated weights.
  model->eval();
  torch::NoGradGuard no_grad;
  z["eval/boundary"] = to_npy(model->boundary_feature(in.floor));
  z["eval/memory"] = to_npy(model->encode(in).first);
  const ModelOutput ev = model->forward(in);
  z["eval/cls_logits"] = to_npy(ev.cls_logits);
  z["eval/mix_params"] = to_npy(ev.mix_params);
  const torch::Tensor params =
      ev.mix_params.reshape({-1, 3 * c.mixture_components()});  // (B K 7, 3M)
  z["mixture/bin_probs"] = to_npy(mixture_bin_probs(params));
  z["mixture/mode"] = to_npy(mixture_mode(params));
  const std::vector<std::pair<double, uint64_t>> draws = {{1.0, 5}, {0.5, 6}};
  for (size_t i = 0; i < draws.size(); ++i) {
    auto gen = at::detail::createCPUGenerator(draws[i].second);
    const std::string key = "mixture/draws_" + std::to_string(i);
    z[key] = to_npy(mixture_sample(params, draws[i].first, gen));
    z[key + "_json"] = NpyArray::from_string(
        Json{{"temperature", draws[i].first}, {"seed", draws[i].second}}.dump());
  }
  put_sampler_runs(z, model, c);
  write_npz(path, z);
}

// $COFS_PARITY_DUMP_DIR: write the dumps there and keep them (to rerun the reference by
// hand); otherwise a temporary file, removed when the reference agrees.
fs::path dump_path(const std::string& name, bool* keep) {
  if (const char* dir = std::getenv("COFS_PARITY_DUMP_DIR")) {
    *keep = true;
    fs::create_directories(dir);
    return fs::path(dir) / ("reference_parity_" + name + ".npz");
  }
  *keep = false;
  return fs::temp_directory_path() /
         ("cofs_reference_parity_" + name + "_" + std::to_string(::getpid()) + ".npz");
}

void expect_reference_agrees(const ModelConfig& c, uint64_t seed, const std::string& name) {
  bool keep = false;
  const fs::path npz = dump_path(name, &keep);
  write_parity_dump(c, seed, npz);
  if (::testing::Test::HasFatalFailure()) return;
  std::string output;
  const int rc = run_reference(npz, &output);
  std::printf("%s", output.c_str());
  EXPECT_EQ(rc, 0) << "the reference disagrees (dump kept at " << npz.string() << "):\n" << output;
  if (rc == 0 && !keep) fs::remove(npz);
}

constexpr const char* kSkipMessage =
    "/usr/bin/python3 with torch and numpy not found (Debian: apt-get install python3-torch "
    "python3-numpy)";

TEST(ReferenceParity, PostNormMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  expect_reference_agrees(parity_config(false), 20240601, "postnorm");
}

TEST(ReferenceParity, PreNormAtissEncodingMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  expect_reference_agrees(parity_config(true), 20240602, "prenorm");
}

TEST(ReferenceParity, ObjectSummaryMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  ModelConfig c = parity_config(false);
  c.object_summary = true;
  expect_reference_agrees(c, 20240603, "summary");
}

// Another decoder order of the attributes (sizes and yaw before the position), with the
// object summary: teacher forcing, loss, gradients and the sampler's runs.
TEST(ReferenceParity, AnotherAttributeOrderMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  ModelConfig c = parity_config(false);
  c.object_summary = true;
  c.attribute_order = "size,angle,translation";
  expect_reference_agrees(c, 20240604, "order");
}

// The occupancy input (beyond the paper): the footprint raster, its CNN and where its
// feature lands, in teacher forcing, loss, gradients and the sampler's runs (C's fixed
// footprints in the scene).
TEST(ReferenceParity, OccupancyMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  ModelConfig c = parity_config(false);
  c.occupancy = true;
  c.occupancy_frame = {-3.0, 3.0, -2.5, 2.5, 0.05, 1.5, 0.05, 1.2, -M_PI, M_PI, 3.1};
  expect_reference_agrees(c, 20240605, "occupancy");
}

// The spatial translation head (beyond the paper): the grid's frame (its buffers, computed
// by the reference and compared before loading), cell features, tx and tz mixtures with
// the other heads padded, the loss and gradients through grid_sample, and the sampler's
// runs drawing tx and tz over the cells. G = 12 > n_mixtures pads the MLP heads.
// The parity case of the translation grid (12 cells, occupancy in a 6 x 5 m frame).
ModelConfig grid_parity_config() {
  ModelConfig c = parity_config(false);
  c.occupancy = true;
  c.occupancy_frame = {-3.0, 3.0, -2.5, 2.5, 0.05, 1.5, 0.05, 1.2, -M_PI, M_PI, 3.1};
  c.translation_grid = 12;
  return c;
}

TEST(ReferenceParity, TranslationGridMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  expect_reference_agrees(grid_parity_config(), 20240606, "grid");
}

// The footprint fit (sizes and yaw drawn first): log(fit) on every cell's tx / tz logit,
// the reference computing it point by point.
TEST(ReferenceParity, TranslationFitMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  ModelConfig c = grid_parity_config();
  c.attribute_order = "size,angle,translation";
  c.translation_fit = true;
  expect_reference_agrees(c, 20240607, "fit");
}

// The class footprint fit in the paper's order: each object's class's footprint at both
// quarter turns, the better fit at each cell.
TEST(ReferenceParity, ClassFootprintFitMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  ModelConfig c = grid_parity_config();
  c.translation_fit = true;
  c.translation_fit_footprint = "class";
  for (int i = 0; i < c.n_classes; ++i) {
    c.class_footprints.insert(c.class_footprints.end(), {0.25 + 0.15 * i, 0.7 - 0.1 * i});
  }
  expect_reference_agrees(c, 20240608, "class fit");
  // With a ceiling class: left out of the occupied floor, its own term zero.
  c.class_overhead.assign(static_cast<size_t>(c.n_classes), 0);
  c.class_overhead[1] = 1;
  expect_reference_agrees(c, 20240609, "class fit, a ceiling class");
}

// The yaw fit (session 34): every yaw component weighed by its mean's wall gaps, the
// reference marching each of the four rays on its own; with the grid and without it; with
// the overlap term (angle_fit_overlap), the reference sampling each point on its own.
TEST(ReferenceParity, AngleFitMatchesPlainPyTorch) {
  if (!reference_available()) GTEST_SKIP() << kSkipMessage;
  ModelConfig c = grid_parity_config();
  c.angle_fit = true;
  expect_reference_agrees(c, 20240610, "angle fit");
  c.translation_grid = 0;
  expect_reference_agrees(c, 20240611, "angle fit without the grid");
  // Session 35: the overlap with the floor objects before, its own weight, a ceiling class.
  c = grid_parity_config();
  c.angle_fit = true;
  c.angle_fit_overlap = true;
  expect_reference_agrees(c, 20240612, "angle fit with overlap");
  c.class_overhead.assign(static_cast<size_t>(c.n_classes), 0);
  c.class_overhead[1] = 1;
  expect_reference_agrees(c, 20240613, "angle fit with overlap, a ceiling class");
  // Session 36: the wall part for some classes only.
  c.angle_fit_walls = "wall_standing";
  c.angle_fit_wall_classes.assign(static_cast<size_t>(c.n_classes), 0);
  c.angle_fit_wall_classes[0] = 1;
  c.angle_fit_wall_classes[2] = 1;
  expect_reference_agrees(c, 20240614, "angle fit with overlap, wall classes");
}

}  // namespace
}  // namespace cofs
