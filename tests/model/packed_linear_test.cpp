// packed_linear (the sampler's linear layers on weights packed once) against a
// double-precision loop: every row-block size (1 to 6 and more than one block), an output
// width that is not a multiple of the panel, no bias; the AVX2 and the portable kernels;
// half panels (weights that are exactly binary16: bit-identical products, half the bytes);
// and PackedLinearCache, which must pack again when the weights change in place. 8-bit
// rows: within the quantisation error bound of the exact product, the two kernels equal
// bit for bit, a row of a batch equal to the row alone, NaN for a non-finite input.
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

// ---- 8-bit rows ------------------------------------------------------------------------

struct Int8Setting {
  ~Int8Setting() { set_packed_int8(false); }
};

// The bound the 8-bit product must keep for output o of row r: with W's row scale
// s = max |w| / 127 and x's block scale t = max |x in the block| / 127, every quantised
// value is within half a step, so |y - exact| <= sum_k |w_k| t/2 + |x_k| s/2 + s t/4, plus
// float rounding of the accumulation (sum_k |w_k x_k| times a few ulps per block).
double int8_bound(const std::vector<float>& x, int64_t r, const std::vector<float>& w, int64_t o,
                  int64_t in) {
  double s = 0;
  for (int64_t k = 0; k < in; ++k)
    s = std::max<double>(s, std::abs(w[static_cast<size_t>(o * in + k)]));
  s /= 127;
  double bound = 0, magnitude = 0;
  for (int64_t b0 = 0; b0 < in; b0 += PackedWeight::kInt8Block) {
    const int64_t b1 = std::min(in, b0 + PackedWeight::kInt8Block);
    double t = 0;
    for (int64_t k = b0; k < b1; ++k)
      t = std::max<double>(t, std::abs(x[static_cast<size_t>(r * in + k)]));
    t /= 127;
    for (int64_t k = b0; k < b1; ++k) {
      const double wk = std::abs(w[static_cast<size_t>(o * in + k)]);
      const double xk = std::abs(x[static_cast<size_t>(r * in + k)]);
      bound += wk * t / 2 + xk * s / 2 + s * t / 4;
      magnitude += wk * xk;
    }
  }
  return bound * (1 + 1e-5) + 1e-5 * magnitude + 1e-6;
}

TEST(PackedLinear, Int8RowsStayWithinTheQuantisationBoundOnBothKernels) {
  std::mt19937 rng(17);
  std::normal_distribution<float> gauss(0.0f, 1.0f);
  for (bool portable : {false, true}) {
    for (int64_t out : {1, 4, 5, 37, 768}) {
      for (int64_t in : {1, 31, 32, 33, 256, 1024}) {
        for (int64_t m : {1, 2}) {  // up to kInt8MaxRows: more rows run on the panels
          std::vector<float> x(static_cast<size_t>(m * in)), w(static_cast<size_t>(out * in));
          for (auto& v : x) v = gauss(rng) * 3.0f;
          for (auto& v : w) v = gauss(rng) * 0.05f;
          x[0] *= 40.0f;  // an outlier: its block gets a coarse scale, the others keep theirs
          const auto b = random_values(static_cast<size_t>(out), rng);
          PackedWeight pw;
          ASSERT_TRUE(pack_int8(pw, w.data(), b.data(), out, in));
          ASSERT_TRUE(pw.int8());
          EXPECT_EQ(pw.in_i8 % PackedWeight::kInt8Block, 0);
          std::vector<float> y(static_cast<size_t>(m * out), -7.0f);
          packed_linear(x.data(), m, pw, y.data(), portable);
          const auto ref = reference(x, m, w, &b, out, in);
          double err2 = 0, ref2 = 0;
          for (int64_t r = 0; r < m; ++r) {
            for (int64_t o = 0; o < out; ++o) {
              const size_t i = static_cast<size_t>(r * out + o);
              const double err = std::abs(y[i] - ref[i]);
              ASSERT_LE(err, int8_bound(x, r, w, o, in))
                  << "portable " << portable << ", out " << out << ", in " << in << ", m " << m
                  << ", row " << r << ", output " << o;
              err2 += err * err;
              ref2 += (ref[i] - b[static_cast<size_t>(o)]) * (ref[i] - b[static_cast<size_t>(o)]);
            }
          }
          // Gaussian data: about 1% relative error, far from the float path's 1e-7 but far
          // from wrong too.
          if (in >= 256 && out >= 37) {
            EXPECT_LT(std::sqrt(err2 / ref2), 0.02) << "out " << out << ", in " << in;
            EXPECT_GT(std::sqrt(err2 / ref2), 1e-4)
                << "out " << out << ", in " << in << ": no quantisation error at all";
          }
        }
      }
    }
  }
}

TEST(PackedLinear, Int8KernelsAgreeBitForBitAndMoreRowsRunOnThePanels) {
  std::mt19937 rng(19);
  for (int64_t in : {20, 256, 1000}) {
    const int64_t out = 103, m = PackedWeight::kInt8MaxRows;
    const auto w = random_values(static_cast<size_t>(out * in), rng);
    const auto b = random_values(static_cast<size_t>(out), rng);
    auto x = random_values(static_cast<size_t>((m + 3) * in), rng);
    x[3] = 0.0f;
    std::fill(x.begin() + in, x.begin() + 2 * in, 0.0f);  // an all-zero row: y = b
    PackedWeight pw;
    ASSERT_TRUE(pack_int8(pw, w.data(), b.data(), out, in));
    std::vector<float> fast(static_cast<size_t>(m * out)), plain(fast.size());
    packed_linear(x.data(), m, pw, fast.data(), false);
    packed_linear(x.data(), m, pw, plain.data(), true);
    EXPECT_EQ(std::memcmp(fast.data(), plain.data(), fast.size() * sizeof(float)), 0)
        << "in " << in << " (AVX2 kernel: " << packed_linear_uses_avx2() << ")";
    for (int64_t o = 0; o < out; ++o) EXPECT_EQ(fast[static_cast<size_t>(out + o)], b[o]);
    for (int64_t r = 0; r < m; ++r) {  // each row of the pair equals the row alone
      std::vector<float> alone(static_cast<size_t>(out));
      packed_linear(x.data() + r * in, 1, pw, alone.data());
      EXPECT_EQ(std::memcmp(alone.data(), fast.data() + r * out, alone.size() * sizeof(float)), 0)
          << "in " << in << ", row " << r;
    }
    // packed_linear_serial (row strides) gives the same rows.
    std::vector<float> strided(static_cast<size_t>(m * (out + 3)), 0.0f);
    packed_linear_serial(x.data(), in, m, pw, strided.data(), out + 3);
    for (int64_t r = 0; r < m; ++r) {
      EXPECT_EQ(std::memcmp(strided.data() + r * (out + 3), fast.data() + r * out,
                            static_cast<size_t>(out) * sizeof(float)),
                0)
          << "serial, row " << r;
    }
    // More rows: the float panels, exactly as a pack without 8-bit rows computes them.
    PackedWeight panels;
    panels.pack_strided(w.data(), b.data(), out, in, in, 1);
    std::vector<float> many(static_cast<size_t>((m + 3) * out)), exact(many.size());
    packed_linear(x.data(), m + 3, pw, many.data());
    packed_linear(x.data(), m + 3, panels, exact.data());
    EXPECT_EQ(std::memcmp(many.data(), exact.data(), many.size() * sizeof(float)), 0)
        << "in " << in << ": " << m + 3 << " rows did not run on the panels";
  }
}

TEST(PackedLinear, Int8RowsGiveNaNForANonFiniteInputAndRefuseNonFiniteWeights) {
  std::mt19937 rng(23);
  const int64_t out = 9, in = 40;
  auto w = random_values(static_cast<size_t>(out * in), rng);
  const auto b = random_values(static_cast<size_t>(out), rng);
  PackedWeight pw;
  ASSERT_TRUE(pack_int8(pw, w.data(), b.data(), out, in));
  for (float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    for (bool portable : {false, true}) {
      auto x = random_values(static_cast<size_t>(2 * in), rng);  // 2 rows: the 8-bit path
      x[static_cast<size_t>(in + 35)] = bad;  // row 1, in the last (partial) block
      std::vector<float> y(static_cast<size_t>(2 * out));
      packed_linear(x.data(), 2, pw, y.data(), portable);
      for (int64_t o = 0; o < out; ++o) {
        EXPECT_TRUE(std::isnan(y[static_cast<size_t>(out + o)])) << bad << " output " << o;
        EXPECT_TRUE(std::isfinite(y[static_cast<size_t>(o)]));
      }
    }
  }
  w[5] = std::numeric_limits<float>::infinity();
  PackedWeight refused;
  EXPECT_FALSE(pack_int8(refused, w.data(), b.data(), out, in));
  EXPECT_FALSE(refused.int8());
}

// The global switch: pack() makes 8-bit rows only while it is on (and the AVX2 kernel
// runs), and the cache packs again when it is switched either way.
TEST(PackedLinear, CachePacksEightBitRowsWhileInt8IsOn) {
  Int8Setting restore;
  torch::manual_seed(4);
  auto w = torch::randn({40, 64}), b = torch::randn({40}), x = torch::randn({2, 64});
  PackedLinearCache cache;
  EXPECT_FALSE(cache.get(w, b)->int8());
  set_packed_int8(true);
  const PackCounts before = packed_weight_counts();
  const auto packed = cache.get(w, b);
  EXPECT_EQ(packed->int8(), packed_linear_uses_avx2());
  if (packed_linear_uses_avx2()) {
    EXPECT_EQ(packed_weight_counts().int8, before.int8 + 1);
    EXPECT_FALSE(packed->empty());  // the panels stay, for products of more rows
  }
  auto want = torch::addmm(b, x, w.t());
  const float scale = want.abs().max().item<float>();  // about 1% error: 3% of the largest
  EXPECT_LT((linear_rows(x, w, b, cache) - want).abs().max().item<float>(), 0.03 * scale);
  set_packed_int8(false);
  EXPECT_FALSE(cache.get(w, b)->int8());
  EXPECT_LT((linear_rows(x, w, b, cache) - want).abs().max().item<float>(), 1e-5);
}

}  // namespace
}  // namespace cofs
