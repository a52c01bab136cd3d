// Speed of the training inner loop on this machine: tokenising one room (rotation +
// floor mask), and one optimizer step of the embedded and paper configurations.
// Run: build/bench/bench_train   (compare rows within one run, not across machines)
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <cstdlib>
#include <numeric>
#include <random>

#include "layout/room_type.h"
#include "model/cofs_model.h"
#include "model/tokenizer.h"
#include "runtime/runtime.h"
#include "synth/synth.h"
#include "train/batch.h"

namespace {

using namespace cofs;

std::vector<Layout> rooms() {
  static const std::vector<Layout> r = synth_rooms(room_type("bedroom"), 3, 64);
  return r;
}

Tokenizer tokenizer() {
  const RoomType& rt = room_type("bedroom");
  AttrBounds b;
  b.lo = {-3, 0, -3, 0.05f, 0.05f, 0.05f, -3.1416f};
  b.hi = {3, 3, 3, 1.5f, 1.5f, 1.5f, 3.1416f};
  return Tokenizer{rt.object_types, b, rt.room_side, 64};
}

void BM_encode_room(benchmark::State& state) {
  const auto rs = rooms();
  const Tokenizer tok = tokenizer();
  size_t i = 0;
  for (auto _ : state) {
    const Layout& r = rs[i++ % rs.size()];
    benchmark::DoNotOptimize(tok.encode(r, 0.7, {}));
  }
}
BENCHMARK(BM_encode_room);

void BM_floor_mask(benchmark::State& state) {
  const auto rs = rooms();
  const Tokenizer tok = tokenizer();
  size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(tok.encode_floor(rs[i++ % rs.size()].floor));
}
BENCHMARK(BM_floor_mask);

ModelConfig config_for(int which) {
  ModelConfig c;     // 0: paper
  if (which == 1) {  // embedded-size
    c.d_model = 128;
    c.value_encoding_dims = 128;
    c.d_ff = 512;
    c.n_encoder_layers = 3;
    c.n_decoder_layers = 3;
    c.head_hidden = 256;
    c.head_hidden2 = 128;
    c.resnet_width = 16;
  } else if (which == 2) {  // tiny (tests)
    c.d_model = 64;
    c.value_encoding_dims = 64;
    c.d_ff = 128;
    c.n_encoder_layers = 1;
    c.n_decoder_layers = 2;
    c.head_hidden = 64;
    c.head_hidden2 = 64;
    c.resnet_width = 8;
  }
  return c;
}

void BM_train_step(benchmark::State& state) {
  runtime_init(
      {std::getenv("COFS_THREADS") ? std::atoi(std::getenv("COFS_THREADS")) : 0, 1, false});
  const ModelConfig cfg = config_for(static_cast<int>(state.range(0)));
  const int64_t batch = state.range(1);
  CofsModel model(cfg);
  model->train();
  torch::optim::AdamW opt(model->parameters(), torch::optim::AdamWOptions(1e-4));
  const auto rs = rooms();
  const Tokenizer tok = tokenizer();
  std::vector<RoomTokens> toks;
  for (int64_t i = 0; i < batch; ++i)
    toks.push_back(tok.encode(rs[static_cast<size_t>(i) % rs.size()], 0.0, {}));
  std::vector<const RoomTokens*> ptrs;
  for (const auto& t : toks) ptrs.push_back(&t);
  std::mt19937_64 rng(1);
  for (auto _ : state) {
    ModelInput in = make_batch(ptrs, cfg, {}, rng, torch::kCPU);
    opt.zero_grad();
    TokenNll nll = model->token_nll(model->forward(in), in);
    auto loss = nll.sum() / nll.count();
    loss.backward();
    opt.step();
  }
  state.counters["samples/s"] = benchmark::Counter(static_cast<double>(batch * state.iterations()),
                                                   benchmark::Counter::kIsRate);
}
BENCHMARK(BM_train_step)
    ->Args({2, 8})
    ->Args({1, 64})
    ->Args({0, 16})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
