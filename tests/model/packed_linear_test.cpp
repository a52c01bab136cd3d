// packed_linear (the sampler's linear layers on weights packed once) against a
// double-precision loop: every row-block size (1 to 6 and more than one block), an output
// width that is not a multiple of the panel, no bias; the AVX2 and the portable kernels;
// half panels (weights that are exactly binary16: bit-identical products, half the bytes);
// and PackedLinearCache, which must pack again when the weights change in place.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstring>
#include <limits>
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
    for (int64_t out : {1, 16, 37, 100, 768}) {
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

// Values rounded to binary16 and back, as `cofs strip --half` stores a checkpoint.
std::vector<float> rounded_to_half(const std::vector<float>& v) {
  auto t = torch::from_blob(const_cast<float*>(v.data()), {static_cast<int64_t>(v.size())})
               .to(torch::kHalf)
               .to(torch::kFloat);
  return std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + v.size());
}

// Restores set_packed_half's default when a test ends, whatever it asserted.
struct HalfSetting {
  ~HalfSetting() { set_packed_half(true); }
};

// dot_product: both kernels within float rounding of a double loop for lengths around
// the 16 lanes (0, tails, several blocks), and equal to a scalar product at length 1.
TEST(PackedLinear, DotProductMatchesADoubleLoopOnBothKernels) {
  std::mt19937 rng(11);
  for (int64_t n : {0, 1, 7, 15, 16, 17, 31, 32, 33, 64, 100}) {
    const auto a = random_values(static_cast<size_t>(n), rng);
    const auto b = random_values(static_cast<size_t>(n), rng);
    double ref = 0, mag = 0;
    for (int64_t i = 0; i < n; ++i) {
      ref += static_cast<double>(a[static_cast<size_t>(i)]) * b[static_cast<size_t>(i)];
      mag += std::abs(static_cast<double>(a[static_cast<size_t>(i)]) * b[static_cast<size_t>(i)]);
    }
    for (bool portable : {false, true}) {
      const float got = dot_product(a.data(), b.data(), n, portable);
      EXPECT_NEAR(got, ref, 1e-6 * mag + 1e-7) << "n " << n << " portable " << portable;
    }
  }
  const float x = 0.3f, y = -1.7f;
  EXPECT_EQ(dot_product(&x, &y, 1), x * y);
}

TEST(PackedLinear, HalfPanelsGiveBitIdenticalProductsInHalfTheBytes) {
  HalfSetting restore;
  std::mt19937 rng(11);
  for (bool portable : {false, true}) {
    for (int64_t out : {1, 37, 768}) {
      for (int64_t in : {1, 5, 256}) {
        auto w = rounded_to_half(random_values(static_cast<size_t>(out * in), rng));
        // Extremes of binary16: subnormals, the largest finite value, zeros of both signs.
        w[0] = std::ldexp(1.0f, -24);
        if (w.size() > 4) {
          w[1] = -std::ldexp(3.0f, -20);
          w[2] = 65504.0f;
          w[3] = -0.0f;
        }
        const auto b = random_values(static_cast<size_t>(out), rng);  // any float: kept in float
        PackedWeight half, full;
        set_packed_half(true);
        half.pack(w.data(), b.data(), out, in);
        set_packed_half(false);
        full.pack(w.data(), b.data(), out, in);
        EXPECT_FALSE(full.half());
        if (!packed_linear_uses_avx2()) {
          // No F16C kernel on this CPU: half panels are never made.
          EXPECT_FALSE(half.half());
          continue;
        }
        ASSERT_TRUE(half.half()) << "out " << out << ", in " << in;
        EXPECT_TRUE(half.panels.empty());
        EXPECT_EQ(half.panels_half.size(), full.panels.size());
        EXPECT_LT(half.bytes(), full.bytes());
        for (int64_t m : {1, 2, 3, 4, 5, 6, 7, 13, 65}) {
          const auto x = random_values(static_cast<size_t>(m * in), rng);
          std::vector<float> yh(static_cast<size_t>(m * out), -7.0f), yf(yh.size(), 3.0f);
          packed_linear(x.data(), m, half, yh.data(), portable);
          packed_linear(x.data(), m, full, yf.data(), portable);
          EXPECT_EQ(std::memcmp(yh.data(), yf.data(), yh.size() * sizeof(float)), 0)
              << "m " << m << ", out " << out << ", in " << in << ", portable " << portable;
          const auto ref = reference(x, m, w, &b, out, in);
          double worst = 0;
          for (size_t i = 0; i < yh.size(); ++i)
            worst = std::max(worst, std::abs(yh[i] - ref[i]) / (1 + std::abs(ref[i])));
          EXPECT_LT(worst, 1e-5 * (1 + std::sqrt(static_cast<double>(in))))
              << "m " << m << ", out " << out << ", in " << in << ", portable " << portable;
        }
      }
    }
  }
}

// One row runs four panels at a time (more FMA chains in flight); each column still sums
// in order, so the row equals the same row inside a block of two, bit for bit, on float
// and on half panels.
TEST(PackedLinear, OneRowEqualsTheSameRowInABlockBitForBit) {
  HalfSetting restore;
  std::mt19937 rng(13);
  for (bool half : {false, true}) {
    set_packed_half(half);
    for (int64_t out : {64, 100, 768}) {
      const int64_t in = 256;
      const auto w = rounded_to_half(random_values(static_cast<size_t>(out * in), rng));
      const auto b = random_values(static_cast<size_t>(out), rng);
      PackedWeight pw;
      pw.pack(w.data(), b.data(), out, in);
      const auto x = random_values(static_cast<size_t>(in), rng);
      std::vector<float> x2(x);
      x2.insert(x2.end(), x.begin(), x.end());
      std::vector<float> y1(static_cast<size_t>(out)), y2(static_cast<size_t>(2 * out));
      packed_linear(x.data(), 1, pw, y1.data());
      packed_linear(x2.data(), 2, pw, y2.data());
      EXPECT_EQ(std::memcmp(y1.data(), y2.data(), y1.size() * sizeof(float)), 0)
          << "out " << out << ", half panels " << pw.half();
    }
  }
}

TEST(PackedLinear, WeightsThatAreNotExactlyHalfKeepFloatPanels) {
  HalfSetting restore;
  std::mt19937 rng(5);
  auto w = rounded_to_half(random_values(40 * 24, rng));
  PackedWeight pw;
  pw.pack(w.data(), nullptr, 40, 24);
  EXPECT_EQ(pw.half(), packed_linear_uses_avx2());
  for (float bad :
       {1.0f + std::ldexp(1.0f, -20), 1e-9f, 1e6f, std::numeric_limits<float>::quiet_NaN()}) {
    auto v = w;
    v[static_cast<size_t>(17 * 24 + 3)] = bad;  // one weight that binary16 cannot hold
    pw.pack(v.data(), nullptr, 40, 24);
    EXPECT_FALSE(pw.half()) << bad;
    EXPECT_EQ(pw.panels.size(), static_cast<size_t>(3 * 24 * PackedWeight::kPanel)) << bad;
  }
  // pack_strided (attention's keys and values) never makes half panels, and a re-pack
  // replaces half panels left from before.
  pw.pack(w.data(), nullptr, 40, 24);
  pw.pack_strided(w.data(), nullptr, 40, 24, 24, 1);
  EXPECT_FALSE(pw.half());
  EXPECT_FALSE(pw.empty());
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
