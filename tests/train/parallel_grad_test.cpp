// Data parallelism over threads (train/parallel_grad.h): the workers' summed gradient is
// the one-worker gradient (dropout 0), also after optimizer steps that the replicas must
// see; with dropout a step is deterministic for a worker count and its seed; a worker's
// error reaches the caller; and the layers' counter-based dropout keeps 1 - p of the
// values, scaled, with the same mask at any thread count.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <thread>

#include "model/cofs_model.h"
#include "model/layers.h"
#include "model/model_fixtures.h"
#include "runtime/runtime.h"
#include "train/parallel_grad.h"

namespace cofs {
namespace {

ModelConfig tiny_config(double dropout) {
  ModelConfig c = test::tiny_model_config();
  c.dropout = dropout;
  return c;
}

// Rows of different lengths (the workers cut their shares to their longest room), the first
// at the full k.
ModelInput random_input(const ModelConfig& c, int64_t b, int64_t k, uint64_t seed) {
  torch::manual_seed(seed);
  ModelInput in = test::random_model_input(c, b, k);
  in.n_objects[0] = k;
  return in;
}

// A fresh model with the parameters of seed 3, in training mode.
CofsModel model_of(const ModelConfig& c) {
  torch::manual_seed(3);
  CofsModel m(c);
  m->train();
  return m;
}

std::vector<torch::Tensor> gradients(CofsModel& m) {
  std::vector<torch::Tensor> g;
  for (const auto& p : m->parameters())
    g.push_back(p.grad().defined() ? p.grad().clone() : torch::zeros_like(p));
  return g;
}

// Two SGD steps (linear in the gradient: AdamW's first step is about lr sign(g), which
// turns the rounding of a gradient near 0 into a step of 2 lr), each on the gradient of the batch's
// mean token NLL with `workers`; returns the second step's gradients (the replicas must follow the
// first update).
std::vector<torch::Tensor> two_steps(const ModelConfig& c, int workers, uint64_t dropout_seed) {
  CofsModel m = model_of(c);
  ParallelGradient pg(m, workers);
  torch::optim::SGD opt(m->parameters(), torch::optim::SGDOptions(0.05));
  std::vector<torch::Tensor> g;
  for (int step = 0; step < 2; ++step) {
    const ModelInput in = random_input(c, 7, 4, 11 + static_cast<uint64_t>(step));
    opt.zero_grad();
    torch::manual_seed(dropout_seed + static_cast<uint64_t>(step));  // one worker's dropout
    double count = 0;
    for (const TokenNll& nll : pg.backward_sum(in, {}, dropout_seed + static_cast<uint64_t>(step)))
      count += nll.count().item<double>();
    scale_gradients(*m, 1.0 / count);
    g = gradients(m);
    opt.step();
  }
  return g;
}

TEST(ParallelGradient, WorkersSumToTheOneWorkerGradientAndFollowTheOptimizer) {
  runtime_init({1, 1, false});
  const ModelConfig c = tiny_config(0.0);
  // The plain step, as the trainer runs it with one worker.
  CofsModel ref = model_of(c);
  torch::optim::SGD opt(ref->parameters(), torch::optim::SGDOptions(0.05));
  std::vector<torch::Tensor> want;
  for (int step = 0; step < 2; ++step) {
    const ModelInput in = random_input(c, 7, 4, 11 + static_cast<uint64_t>(step));
    opt.zero_grad();
    TokenNll nll = ref->token_nll(ref->forward(in), in);
    (nll.sum() / nll.count()).backward();
    want = gradients(ref);
    opt.step();
  }
  for (int workers : {1, 2, 3, 8}) {  // 8 > 7 rows: one row each, one idle
    const auto got = two_steps(c, workers, 5);
    ASSERT_EQ(got.size(), want.size());
    for (size_t i = 0; i < want.size(); ++i) {
      const double scale = want[i].abs().max().item<double>() + 1e-6;
      EXPECT_LT((got[i] - want[i]).abs().max().item<double>() / scale, 1e-4)
          << "workers " << workers << " parameter " << i;
    }
  }
}

TEST(ParallelGradient, WithDropoutAStepIsDeterministicForItsWorkerCountAndSeed) {
  runtime_init({1, 1, false});
  const ModelConfig c = tiny_config(0.3);
  const auto a = two_steps(c, 3, 21);
  const auto b = two_steps(c, 3, 21);
  const auto other = two_steps(c, 3, 22);
  bool all_equal = true, any_differs = false;
  for (size_t i = 0; i < a.size(); ++i) {
    all_equal = all_equal && torch::equal(a[i], b[i]);
    any_differs = any_differs || !torch::equal(a[i], other[i]);
  }
  EXPECT_TRUE(all_equal) << "the same seed gave other gradients";
  EXPECT_TRUE(any_differs) << "another dropout seed gave the same gradients";
}

TEST(ParallelGradient, AWorkersErrorReachesTheCaller) {
  runtime_init({1, 1, false});
  const ModelConfig c = tiny_config(0.0);
  CofsModel m = model_of(c);
  ParallelGradient pg(m, 2);
  ModelInput in = random_input(c, 4, 3, 1);
  in.seq_val = in.seq_val.narrow(2, 0, 5);  // (B, K, 5): not the 7 attributes
  EXPECT_THROW(pg.backward_sum(in, {}, 1), std::exception);
  EXPECT_THROW(ParallelGradient(m, 0), c10::Error);
}

// torch::nn::Dropout's semantics, from the layers' counter-based generator: about 1 - p of
// the values kept and scaled by 1 / (1 - p), the rest zero; the same mask for the same seed
// at one thread and at two; another seed, another mask; eval mode the identity.
TEST(Dropout, KeepsOneMinusPScaledAndIsTheSameAtAnyThreadCount) {
  torch::manual_seed(1);
  EncoderLayer layer(32, 4, 64, 0.25, false);
  layer->train();
  // (16, 128, 32): every dropout of the layer has more elements than one parallel chunk.
  const torch::Tensor x = torch::rand({16, 128, 32});
  auto run = [&](int threads, uint64_t seed) {
    runtime_init({threads, 1, false});
    DropoutGeneratorScope scope(seed);
    return layer->forward(x, {});
  };
  EXPECT_TRUE(torch::equal(run(1, 7), run(2, 7)));
  EXPECT_FALSE(torch::equal(run(1, 7), run(1, 8)));
  // The mask statistics, through the attention module's dropout on its probabilities: with
  // one key every probability is 1, so the output of a zero-bias out_proj is proportional
  // to the kept share.
  runtime_init({1, 1, false});
  DropoutGeneratorScope scope(9);
  MultiheadAttention attn(4, 1, 0.25);
  attn->train();
  torch::NoGradGuard ng;
  attn->out_proj->weight.copy_(torch::eye(4));
  attn->out_proj->bias.zero_();
  attn->in_proj_weight.copy_(torch::cat({torch::eye(4), torch::eye(4), torch::eye(4)}, 0));
  attn->in_proj_bias.zero_();
  const torch::Tensor q = torch::ones({20000, 1, 4});
  const torch::Tensor out = attn->forward(q, q, {}).select(2, 0).flatten();  // (20000)
  const double scale = 1.0 / 0.75;
  const auto kept = (out - scale).abs() < 1e-5;
  const auto dropped = out.abs() < 1e-7;
  EXPECT_TRUE((kept | dropped).all().item<bool>()) << "values other than 0 and 1 / (1 - p)";
  const double share = kept.to(torch::kDouble).mean().item<double>();
  EXPECT_NEAR(share, 0.75, 0.015);  // binomial sd 0.003
  attn->eval();
  EXPECT_TRUE(torch::allclose(attn->forward(q, q, {}), q));
}

}  // namespace
}  // namespace cofs
