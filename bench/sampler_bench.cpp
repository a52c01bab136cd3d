// Where the batch-1 sampler's time goes, phase by phase, on the paper configuration
// with random weights (bedroom, k objects): the boundary feature g_psi (oneDNN, and
// LibTorch's own convolutions), one encoder run
// g_phi, set_memory (the decoder's cross-attention keys/values), a decoder step right
// after set_memory at position p (what refresh-token pays at every token: layers 1.. over
// the whole prefix), an incremental decoder step (refresh once / object: one new row),
// and the heads. `cofs bench` times whole sampling runs; this splits them.
// Run: build/bench/bench_sampler   (compare rows within one run, not across machines)
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <cstdlib>

#include "layout/layout.h"
#include "model/cofs_model.h"
#include "model/layers.h"
#include "model/packed_linear.h"
#include "runtime/runtime.h"

namespace {

using namespace cofs;

struct Fixture {
  ModelConfig cfg;  // the paper configuration (ModelConfig's defaults)
  CofsModel model{nullptr};
  ModelInput in;
  torch::Tensor boundary;  // (1, D)
  explicit Fixture(int64_t k) {
    runtime_init(
        {std::getenv("COFS_THREADS") ? std::atoi(std::getenv("COFS_THREADS")) : 1, 1, false});
    torch::manual_seed(1);
    model = CofsModel(cfg);
    model->eval();
    in.floor = (torch::rand({1, 1, cfg.mask_size, cfg.mask_size}) > 0.5).to(torch::kFloat);
    in.cond_cls = torch::randint(cfg.n_classes, {1, k}, torch::kLong);
    in.cond_val = torch::rand({1, k, kNumAttrs}) * 2 - 1;
    in.cond_masked = torch::rand({1, k, kNumAttrs}) > 0.5;
    in.seq_cls = in.cond_cls.clone();
    in.seq_val = in.cond_val.clone();
    in.n_objects = torch::full({1}, k, torch::kLong);
    c10::InferenceMode guard;
    boundary = model->boundary_feature(in.floor);
  }
};

void BM_boundary_feature(benchmark::State& state) {
  Fixture f(8);
  c10::InferenceMode guard;
  for (auto _ : state) benchmark::DoNotOptimize(f.model->boundary_feature(f.in.floor));
}
BENCHMARK(BM_boundary_feature)->Unit(benchmark::kMillisecond);

// The same ResNet-18 through LibTorch's own convolution choice (its im2col path at batch 1).
void BM_boundary_feature_native(benchmark::State& state) {
  Fixture f(8);
  c10::InferenceMode guard;
  for (auto _ : state) benchmark::DoNotOptimize(f.model->boundary_encoder->forward(f.in.floor));
}
BENCHMARK(BM_boundary_feature_native)->Unit(benchmark::kMillisecond);

void BM_encode(benchmark::State& state) {
  Fixture f(state.range(0));
  c10::InferenceMode guard;
  for (auto _ : state) benchmark::DoNotOptimize(f.model->encode(f.in, f.boundary).first);
}
BENCHMARK(BM_encode)->Arg(8)->Unit(benchmark::kMillisecond);

void BM_set_memory(benchmark::State& state) {
  Fixture f(8);
  c10::InferenceMode guard;
  auto mem = f.model->encode(f.in, f.boundary);
  DecoderCache cache;
  for (auto _ : state) {
    f.model->set_memory(cache, mem.first, mem.second);
    benchmark::DoNotOptimize(cache.memory_kv[0].k);
  }
}
BENCHMARK(BM_set_memory)->Unit(benchmark::kMillisecond);

// A decoder cache holding positions [0, p) under the encoder's memory (call in
// InferenceMode).
struct PrimedCache {
  std::pair<torch::Tensor, torch::Tensor> mem;  // memory (1, T', D) and its mask
  DecoderCache cache;
  PrimedCache(Fixture& f, int64_t p) : mem(f.model->encode(f.in, f.boundary)) {
    f.model->set_memory(cache, mem.first, mem.second);
    f.model->decode_step(cache, f.in.seq_cls, f.in.seq_val, p - 1);
  }
};

// Refresh token: set_memory, then the decoder state at position p (layers 1.. over the
// whole prefix of p + 1 positions under the new memory).
void BM_decode_after_refresh(benchmark::State& state) {
  Fixture f(8);
  c10::InferenceMode guard;
  const int64_t p = state.range(0);
  PrimedCache primed(f, p);
  auto& [mem, cache] = primed;
  for (auto _ : state) {
    f.model->set_memory(cache, mem.first, mem.second);
    benchmark::DoNotOptimize(f.model->decode_step(cache, f.in.seq_cls, f.in.seq_val, p));
  }
}
BENCHMARK(BM_decode_after_refresh)->Arg(1)->Arg(32)->Arg(63)->Unit(benchmark::kMillisecond);

// Refresh once: one new position fed through every layer (memory unchanged).
void BM_decode_incremental(benchmark::State& state) {
  Fixture f(8);
  c10::InferenceMode guard;
  const int64_t p = state.range(0);
  PrimedCache primed(f, p);
  DecoderCache& cache = primed.cache;
  for (auto _ : state) {
    cache.truncate(p);
    benchmark::DoNotOptimize(f.model->decode_step(cache, f.in.seq_cls, f.in.seq_val, p));
  }
}
BENCHMARK(BM_decode_incremental)->Arg(1)->Arg(32)->Arg(63)->Unit(benchmark::kMicrosecond);

void BM_heads(benchmark::State& state) {
  Fixture f(8);
  c10::InferenceMode guard;
  auto h = torch::randn({1, f.cfg.d_model});
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.model->class_logits_step(h));
    benchmark::DoNotOptimize(f.model->mixture_params_step(h, 0));
  }
}
BENCHMARK(BM_heads)->Unit(benchmark::kMicrosecond);

// One linear layer of the decoder (in_proj: 768 x 256) on m rows: the BLAS (linear_rows:
// GEMV for one row, GEMM otherwise) against packed_linear.
void BM_linear_blas(benchmark::State& state) {
  runtime_init(
      {std::getenv("COFS_THREADS") ? std::atoi(std::getenv("COFS_THREADS")) : 1, 1, false});
  const int64_t m = state.range(0), out = state.range(1), in = state.range(2);
  auto x = torch::randn({m, in}), w = torch::randn({out, in}), b = torch::randn({out});
  c10::InferenceMode guard;
  for (auto _ : state) benchmark::DoNotOptimize(linear_rows(x, w, b));
}
void BM_linear_packed(benchmark::State& state) {
  runtime_init(
      {std::getenv("COFS_THREADS") ? std::atoi(std::getenv("COFS_THREADS")) : 1, 1, false});
  const int64_t m = state.range(0), out = state.range(1), in = state.range(2);
  auto x = torch::randn({m, in}), w = torch::randn({out, in}), b = torch::randn({out});
  PackedWeight pw;
  pw.pack(w.data_ptr<float>(), b.data_ptr<float>(), out, in);
  auto y = torch::empty({m, out});
  for (auto _ : state) {
    packed_linear(x.data_ptr<float>(), m, pw, y.data_ptr<float>());
    benchmark::DoNotOptimize(y.data_ptr<float>());
  }
}
#define COFS_LINEAR_ARGS                                          \
  ArgsProduct({{1, 2, 8, 32, 65, 260, 1040, 4160}, {768}, {256}}) \
      ->Args({1, 256, 1024})                                      \
      ->Args({65, 256, 1024})
BENCHMARK(BM_linear_blas)->COFS_LINEAR_ARGS->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_linear_packed)->COFS_LINEAR_ARGS->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
