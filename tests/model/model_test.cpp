// Shapes of every stage, the parameter count of the paper configuration, and the
// mixture-of-logistics likelihood against a direct computation.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "model/cofs_model.h"
#include "model/mixture.h"
#include "model/model_fixtures.h"
#include "model/resnet.h"

namespace cofs {
namespace {

// The boundary encoder's eval path (oneDNN, BatchNorm folded into the convolutions)
// against forward() in eval mode, at batch 1 and 3, with trained-looking BatchNorm
// statistics; and again after the statistics change in place (the folded weights must
// follow), and in training mode (forward() itself).
TEST(ResNet18, EvalPathMatchesForwardAndFollowsChangedStatistics) {
  torch::manual_seed(5);
  ResNet18 net(1, 8, 32);
  {
    torch::NoGradGuard no_grad;
    for (auto& m : net->modules(false)) {
      if (auto* bn = m->as<torch::nn::BatchNorm2d>()) {
        bn->running_mean.uniform_(-0.5, 0.5);
        bn->running_var.uniform_(0.5, 2.0);
        bn->weight.uniform_(0.5, 1.5);
        bn->bias.uniform_(-0.2, 0.2);
      }
    }
  }
  net->eval();
  auto check = [&](const torch::Tensor& x, const std::string& what) {
    torch::NoGradGuard no_grad;
    auto want = net->forward(x);
    auto got = net->forward_eval(x);
    ASSERT_EQ(got.sizes(), want.sizes()) << what;
    EXPECT_LT((got - want).abs().max().item<float>(), 1e-4 * (1 + want.abs().max().item<float>()))
        << what;
  };
  auto x1 = (torch::rand({1, 1, 64, 64}) > 0.4).to(torch::kFloat);
  auto x3 = (torch::rand({3, 1, 64, 64}) > 0.4).to(torch::kFloat);
  check(x1, "batch 1");
  check(x3, "batch 3");
  {
    torch::NoGradGuard no_grad;
    net->bn1->running_mean.add_(0.3);
    net->conv1->weight.mul_(1.5);
  }
  check(x1, "after BatchNorm and weights changed in place");
  net->train();
  auto a = net->forward_eval(x3), b = net->forward(x3);  // training mode: forward() itself
  EXPECT_LT((a - b).abs().max().item<float>(), 1e-5);
}

TEST(CofsModel, PaperConfigurationHasAbout19_44MParameters) {
  ModelConfig c;  // defaults are the paper configuration (bedroom: 21 classes, 13 objects)
  CofsModel m(c);
  const double n = static_cast<double>(count_parameters(*m));
  EXPECT_NEAR(n / 19.44e6, 1.0, 0.01) << "parameters: " << n;
  std::printf("paper configuration: %.0f parameters (ResNet-18 %.0f)\n", n,
              static_cast<double>(count_parameters(*m->boundary_encoder)));
  const double resnet = static_cast<double>(count_parameters(*m->boundary_encoder));
  EXPECT_GT(resnet, 10e6);
  EXPECT_LT(resnet, 12e6);
}

TEST(CofsModel, ShapesOfEveryStage) {
  torch::manual_seed(0);
  const ModelConfig c = test::tiny_model_config();
  CofsModel m(c);
  const int64_t b = 3, k = 4, t = k * kTokensPerObject;
  ModelInput in = test::random_model_input(c, b, k);
  auto feat = m->boundary_encoder(in.floor);
  EXPECT_EQ(feat.sizes(), torch::IntArrayRef({b, c.d_model}));
  auto [memory, mmask] = m->encode(in);
  EXPECT_EQ(memory.sizes(), torch::IntArrayRef({b, t + 1, c.d_model}));
  EXPECT_EQ(mmask.sizes(), torch::IntArrayRef({b, 1, 1, t + 1}));
  auto h = m->decode(memory, mmask, in.seq_cls, in.seq_val, t + 1);
  EXPECT_EQ(h.sizes(), torch::IntArrayRef({b, t + 1, c.d_model}));
  auto out = m->heads(h, k);
  EXPECT_EQ(out.cls_logits.sizes(), torch::IntArrayRef({b, k + 1, c.n_classes + 1}));
  EXPECT_EQ(out.mix_params.sizes(), torch::IntArrayRef({b, k, 7, 3 * c.n_mixtures}));
  auto nll = m->token_nll(out, in);
  EXPECT_TRUE(torch::isfinite(nll.sum()).item<bool>());
  EXPECT_EQ(nll.count().item<int64_t>(), (in.n_objects.sum().item<int64_t>() * 8 + b));
}

TEST(CofsModel, DecoderIsCausalAndPrefixConsistent) {
  torch::manual_seed(1);
  const ModelConfig c = test::tiny_model_config();
  CofsModel m(c);
  m->eval();
  ModelInput in = test::random_model_input(c, 2, 3);
  auto [memory, mmask] = m->encode(in);
  auto full = m->decode(memory, mmask, in.seq_cls, in.seq_val, 25);
  auto prefix = m->decode(memory, mmask, in.seq_cls, in.seq_val, 10);
  EXPECT_TRUE(torch::allclose(full.narrow(1, 0, 10), prefix, 1e-4, 1e-5));
}

// Information flow: with C all MASK, the yaw head of object 0 must see the object's
// position (tokens tx, tz earlier in the sequence) through the decoder's self-attention.
TEST(CofsModel, YawHeadReceivesThePositionTokens) {
  torch::manual_seed(3);
  const ModelConfig c = test::tiny_model_config();
  CofsModel m(c);
  m->eval();
  ModelInput in = test::random_model_input(c, 2, 3);
  in.cond_masked.fill_(true);
  in.cond_cls.fill_(c.mask_token());
  in.n_objects.fill_(3);
  in.seq_val.requires_grad_(true);
  in.cond_val = in.seq_val.detach();
  ModelOutput out = m->forward(in);
  auto yaw = out.mix_params.select(1, 0).select(1, 6);           // (B, 3M)
  auto g = torch::autograd::grad({yaw.sum()}, {in.seq_val})[0];  // (B, K, 7)
  const double g_tx = g.select(1, 0).select(1, 0).abs().sum().item<double>();
  const double g_tz = g.select(1, 0).select(1, 2).abs().sum().item<double>();
  const double g_sz = g.select(1, 0).select(1, 5).abs().sum().item<double>();
  const double g_later = g.select(1, 1).abs().sum().item<double>();
  std::printf("d yaw / d tx %.4g, tz %.4g, sz %.4g, next object %.4g\n", g_tx, g_tz, g_sz, g_later);
  EXPECT_GT(g_tx, 1e-3 * g_sz);
  EXPECT_GT(g_tz, 1e-3 * g_sz);
  EXPECT_EQ(g_later, 0.0);  // causal
}

// With the object summary (random weights), a change to object 1's tokens leaves every
// output that predicts object 0 or 1 (or reads them only) unchanged, and reaches the
// later ones; its gradient reaches the summary's weights.
TEST(CofsModel, ObjectSummaryIsCausalAndTrains) {
  torch::manual_seed(4);
  ModelConfig c = test::tiny_model_config();
  c.object_summary = true;
  CofsModel m(c);
  {
    torch::NoGradGuard no_grad;
    m->object_summary->weight.normal_(0.0, 0.05);
  }
  m->eval();
  ModelInput in = test::random_model_input(c, 2, 3);
  in.n_objects.fill_(3);
  auto [memory, mmask] = m->encode(in);
  ModelInput changed = in;
  changed.seq_val = in.seq_val.clone();
  changed.seq_val.select(1, 1).select(1, 6).mul_(-0.5);  // object 1's yaw: token 15
  auto a = m->decode(memory, mmask, in.seq_cls, in.seq_val, 25);
  auto b = m->decode(memory, mmask, changed.seq_cls, changed.seq_val, 25);
  // Position p reads token p - 1: positions <= 15 do not read token 15.
  EXPECT_TRUE(torch::equal(a.narrow(1, 0, 16), b.narrow(1, 0, 16)));
  EXPECT_GT((a.select(1, 16) - b.select(1, 16)).abs().max().item<double>(), 1e-4);
  m->train();
  auto out = m->forward(in);
  auto loss = m->token_nll(out, in).sum();
  loss.backward();
  EXPECT_GT(m->object_summary->weight.grad().abs().sum().item<double>(), 0.0);
}

TEST(CofsModel, PaddingObjectsDoNotChangeValidOutputs) {
  torch::manual_seed(2);
  const ModelConfig c = test::tiny_model_config();
  CofsModel m(c);
  m->eval();
  ModelInput in = test::random_model_input(c, 1, 4);
  in.n_objects = torch::tensor({2}, torch::kLong);
  auto a = m->forward(in);
  ModelInput in2 = in;
  in2.cond_cls = in.cond_cls.clone();
  in2.cond_cls.index_put_({0, 3}, 0);
  in2.cond_val = in.cond_val.clone();
  in2.cond_val.index_put_({0, 3}, 0.7);
  auto b = m->forward(in2);
  // Object slots 0, 1 and the end position 2 only see valid tokens.
  EXPECT_TRUE(
      torch::allclose(a.cls_logits.narrow(1, 0, 3), b.cls_logits.narrow(1, 0, 3), 1e-4, 1e-5));
}

TEST(ModelConfigTest, JsonRoundTripAndValidation) {
  ModelConfig c = test::tiny_model_config();
  const ModelConfig back = ModelConfig::from_json(c.to_json(), "test");
  EXPECT_EQ(back.to_json(), c.to_json());
  EXPECT_THROW(ModelConfig::from_json("{\"d_model\": 30, \"n_heads\": 4}", "x"), InputError);
  EXPECT_THROW(ModelConfig::from_json("{\"bogus\": 1}", "x"), InputError);
  EXPECT_THROW(ModelConfig::from_json("not json", "x"), InputError);
  EXPECT_THROW(c.set("n_heads", "three"), InputError);
  // The object summary (beyond the paper) is off unless set, and travels in the JSON.
  EXPECT_FALSE(ModelConfig::from_json("{}", "x").object_summary);
  c.set("object_summary", "true");
  EXPECT_TRUE(ModelConfig::from_json(c.to_json(), "x").object_summary);
  EXPECT_THROW(c.set("object_summary", "maybe"), InputError);
}

TEST(ModelConfigTest, AttributeOrderIsAPermutationOfTheThreeGroups) {
  ModelConfig c = test::tiny_model_config();
  using Slots = std::array<int, kTokensPerObject>;
  EXPECT_EQ(c.decoder_tokens(), (Slots{0, 1, 2, 3, 4, 5, 6, 7}));  // the paper's order
  EXPECT_EQ(ModelConfig::from_json("{}", "x").attribute_order, "translation,size,angle");
  c.set("attribute_order", "size,angle,translation");
  EXPECT_EQ(c.decoder_tokens(), (Slots{0, 4, 5, 6, 7, 1, 2, 3}));
  EXPECT_EQ(c.decoder_slots(), (Slots{0, 5, 6, 7, 1, 2, 3, 4}));
  EXPECT_EQ(ModelConfig::from_json(c.to_json(), "x").decoder_tokens(), c.decoder_tokens());
  c.set("attribute_order", "angle,translation,size");
  EXPECT_EQ(c.decoder_tokens(), (Slots{0, 7, 1, 2, 3, 4, 5, 6}));
  for (const char* bad :
       {"size,angle", "size,size,angle", "position,size,angle", "", "translation,size,angle,",
        "translation, size, angle", "translation,size,angle,size"}) {
    c.attribute_order = bad;
    try {
      c.validate();
      ADD_FAILURE() << "'" << bad << "' accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("'") + bad + "'"), std::string::npos)
          << e.what();
    }
  }
  EXPECT_THROW(ModelConfig::from_json("{\"attribute_order\": \"size\"}", "x"), InputError);
}

// Direct computation of the discretised logistic mixture likelihood of one value.
double direct_nll(const std::vector<double>& logits, const std::vector<double>& mu,
                  const std::vector<double>& log_s, double x) {
  const double b = 1.0 / 255.0;
  double zmax = -1e300;
  for (double l : logits) zmax = std::max(zmax, l);
  double z = 0;
  for (double l : logits) z += std::exp(l - zmax);
  double p = 0;
  for (size_t i = 0; i < logits.size(); ++i) {
    const double s = std::exp(std::max(log_s[i], -7.0));
    auto cdf = [&](double v) { return 1.0 / (1.0 + std::exp(-(v - mu[i]) / s)); };
    const double hi = x > 0.999 ? 1.0 : cdf(x + b);
    const double lo = x < -0.999 ? 0.0 : cdf(x - b);
    p += std::exp(logits[i] - zmax) / z * (hi - lo);
  }
  return -std::log(p);
}

TEST(Mixture, NllMatchesDirectComputation) {
  torch::manual_seed(3);
  const int m = 10;
  auto params = torch::randn({6, 3 * m}, torch::kDouble);
  params.narrow(1, 2 * m, m).mul_(0.5).sub_(2.0);  // moderate scales
  auto x = torch::tensor({-1.0, -0.5, 0.0, 0.3, 0.999 + 0.0005, 1.0}, torch::kDouble);
  auto nll = mixture_nll(params, x);
  for (int64_t r = 0; r < 6; ++r) {
    std::vector<double> l(m), mu(m), ls(m);
    for (int i = 0; i < m; ++i) {
      l[i] = params[r][i].item<double>();
      mu[i] = params[r][m + i].item<double>();
      ls[i] = params[r][2 * m + i].item<double>();
    }
    EXPECT_NEAR(nll[r].item<double>(), direct_nll(l, mu, ls, x[r].item<double>()), 1e-6) << r;
  }
}

TEST(Mixture, BinProbabilitiesSumToOneAndMatchNll) {
  torch::manual_seed(4);
  auto params = torch::randn({4, 30}, torch::kDouble);
  auto probs = mixture_bin_probs(params);
  EXPECT_EQ(probs.size(-1), kMixtureBins);
  EXPECT_TRUE(torch::allclose(probs.sum(-1), torch::ones({4}, torch::kDouble), 1e-9, 1e-9));
  // The NLL of a bin centre is minus the log of that bin's probability.
  auto centres = torch::linspace(-1.0, 1.0, kMixtureBins, torch::kDouble);
  auto x = centres.index({torch::tensor({0, 17, 128, 255})});
  auto nll = mixture_nll(params, x);
  for (int r = 0; r < 4; ++r) {
    const int64_t bin = std::vector<int64_t>{0, 17, 128, 255}[static_cast<size_t>(r)];
    const double p = probs[r][bin].item<double>();
    if (p > 1e-4) {
      EXPECT_NEAR(nll[r].item<double>(), -std::log(p), 1e-6);
    }
  }
}

TEST(Mixture, SamplesStayInRangeAndFollowTheMode) {
  auto params = torch::zeros({1000, 30});
  params.narrow(1, 0, 10).fill_(-10.0);
  params.index_put_({torch::indexing::Slice(), 3}, 10.0);  // component 3 dominates
  params.index_put_({torch::indexing::Slice(), 13}, 0.4);  // its mean
  params.narrow(1, 20, 10).fill_(-4.0);                    // small scales
  auto gen = at::detail::createCPUGenerator(7);
  auto s = mixture_sample(params, 1.0, gen);
  EXPECT_LE(s.max().item<float>(), 1.0f);
  EXPECT_GE(s.min().item<float>(), -1.0f);
  EXPECT_NEAR(s.mean().item<float>(), 0.4f, 0.01f);
  EXPECT_NEAR(mixture_mode(params)[0].item<float>(), 0.4f, 1e-6);
}

}  // namespace
}  // namespace cofs
