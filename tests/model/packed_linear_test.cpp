// packed_linear (the sampler's linear layers on weights packed once) against a
// double-precision loop: every row-block size (1 to 6 and more than one block), an output
// width that is not a multiple of the panel, no bias; the AVX2 and the portable kernels;
// and PackedLinearCache, which must pack again when the weights change in place.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <random>
#include <vector>

#include "model/layers.h"
#include "model/packed_linear.h"

namespace cofs {
namespace {

// y (m, out) = x W^T + b in double.
std::vector<double> reference(const std::vector<float>& x, int64_t m, const std::vector<float>& w,
                              const std::vector<float>* b, int64_t out, int64_t in) {
  std::vector<double> y(static_cast<size_t>(m * out));
  for (int64_t r = 0; r < m; ++r) {
    for (int64_t o = 0; o < out; ++o) {
      double s = b ? (*b)[static_cast<size_t>(o)] : 0.0;
      for (int64_t k = 0; k < in; ++k)
        s += static_cast<double>(x[static_cast<size_t>(r * in + k)]) *
             w[static_cast<size_t>(o * in + k)];
      y[static_cast<size_t>(r * out + o)] = s;
    }
  }
  return y;
}

std::vector<float> random_values(size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

TEST(PackedLinear, MatchesADoubleLoopForEveryRowCountAndWidth) {
  std::mt19937 rng(7);
  for (bool portable : {false, true}) {
    for (int64_t out : {1, 16, 37, 768}) {
      for (int64_t in : {1, 5, 256}) {
        for (int64_t m : {1, 2, 3, 4, 5, 6, 7, 13, 65}) {
          const auto x = random_values(static_cast<size_t>(m * in), rng);
          const auto w = random_values(static_cast<size_t>(out * in), rng);
          const auto b = random_values(static_cast<size_t>(out), rng);
          for (bool with_bias : {true, false}) {
            PackedWeight pw;
            pw.pack(w.data(), with_bias ? b.data() : nullptr, out, in);
            std::vector<float> y(static_cast<size_t>(m * out), -7.0f);
            packed_linear(x.data(), m, pw, y.data(), portable);
            const auto ref = reference(x, m, w, with_bias ? &b : nullptr, out, in);
            double worst = 0;
            for (size_t i = 0; i < y.size(); ++i) worst = std::max(worst, std::abs(y[i] - ref[i]));
            EXPECT_LT(worst, 1e-5 * (1 + std::sqrt(static_cast<double>(in))))
                << "m " << m << ", out " << out << ", in " << in << ", bias " << with_bias
                << ", portable " << portable;
          }
        }
      }
    }
  }
}

TEST(PackedLinear, CacheRepacksWeightsChangedInPlaceOrReplaced) {
  torch::manual_seed(3);
  auto w = torch::randn({40, 24}), b = torch::randn({40}), x = torch::randn({3, 24});
  PackedLinearCache cache;
  auto expect_linear = [&](const std::string& what) {
    auto want = torch::addmm(b, x, w.t());
    auto got = linear_rows(x, w, b, cache);
    EXPECT_LT((got - want).abs().max().item<float>(), 1e-5) << what;
  };
  expect_linear("first call");
  expect_linear("second call (the packed weights reused)");
  {
    torch::NoGradGuard no_grad;
    w.mul_(-2.0);  // an optimizer step or a checkpoint load writes in place
    b.add_(1.0);
  }
  expect_linear("after an in-place update");
  w = torch::randn({40, 24});
  expect_linear("after the weights were replaced");
  // One row (a matrix-vector product) and a leading batch shape (B, T, in).
  auto x3 = torch::randn({2, 5, 24});
  auto got = linear_rows(x3, w, b, cache);
  EXPECT_EQ(got.sizes(), (std::vector<int64_t>{2, 5, 40}));
  EXPECT_LT((got - torch::matmul(x3, w.t()) - b).abs().max().item<float>(), 1e-5);
}

TEST(PackedLinear, WeightsItCannotPackGoThroughTheBlas) {
  auto w = torch::randn({24, 40}).t(), b = torch::randn({40}), x = torch::randn({2, 24});
  ASSERT_FALSE(w.is_contiguous());
  PackedLinearCache cache;
  EXPECT_EQ(cache.get(w, b), nullptr);
  EXPECT_LT((linear_rows(x, w, b, cache) - torch::addmm(b, x, w.t())).abs().max().item<float>(),
            1e-5);
  EXPECT_NE(cache.get(w.contiguous(), b), nullptr);
  EXPECT_EQ(cache.get(w.contiguous().to(torch::kDouble), b), nullptr);
}

}  // namespace
}  // namespace cofs
