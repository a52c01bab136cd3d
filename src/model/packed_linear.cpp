#include "model/packed_linear.h"

#include <ATen/Parallel.h>
#include <immintrin.h>

#include <algorithm>
#include <cstring>

#include "model/flops.h"

namespace cofs {

namespace {

constexpr int64_t kP = PackedWeight::kPanel;
constexpr int kRowBlock = 6;  // rows per register block: 12 accumulators + 2 weights + 1 x

// Rows [0, R) of x (R, in) against one panel (in, kP): y[r][c] = bias[c] + sum_k x[r][k]
// panel[k][c] for the first `cols` columns. The portable version (the compiler vectorises
// the inner loop at whatever the build targets).
template <int R>
void block_portable(const float* x, int64_t ldx, int64_t in, const float* panel, const float* bias,
                    float* y, int64_t ldy, int64_t cols) {
  float acc[R][kP];
  for (int r = 0; r < R; ++r) std::memcpy(acc[r], bias, sizeof(float) * kP);
  for (int64_t k = 0; k < in; ++k) {
    const float* w = panel + k * kP;
    for (int r = 0; r < R; ++r) {
      const float xr = x[r * ldx + k];
      for (int64_t c = 0; c < kP; ++c) acc[r][c] += xr * w[c];
    }
  }
  for (int r = 0; r < R; ++r)
    std::memcpy(y + r * ldy, acc[r], sizeof(float) * static_cast<size_t>(cols));
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define COFS_PACKED_AVX2 1
// Accumulators are named variables, not arrays: GCC keeps an array of __m256 in memory
// and stores it back on every iteration (half the FMA rate).
template <int R>
__attribute__((target("avx2,fma"))) void block_avx2(const float* x, int64_t ldx, int64_t in,
                                                    const float* panel, const float* bias, float* y,
                                                    int64_t ldy, int64_t cols) {
  static_assert(R >= 1 && R <= 6, "block_avx2: 1 to 6 rows");
  const __m256 b0 = _mm256_loadu_ps(bias), b1 = _mm256_loadu_ps(bias + 8);
  __m256 a00 = b0, a01 = b1, a10 = b0, a11 = b1, a20 = b0, a21 = b1;
  __m256 a30 = b0, a31 = b1, a40 = b0, a41 = b1, a50 = b0, a51 = b1;
  const float* x0 = x;
  for (int64_t k = 0; k < in; ++k, ++x0) {
    const __m256 w0 = _mm256_loadu_ps(panel + k * kP), w1 = _mm256_loadu_ps(panel + k * kP + 8);
    __m256 xr = _mm256_broadcast_ss(x0);
    a00 = _mm256_fmadd_ps(xr, w0, a00);
    a01 = _mm256_fmadd_ps(xr, w1, a01);
    if constexpr (R > 1) {
      xr = _mm256_broadcast_ss(x0 + ldx);
      a10 = _mm256_fmadd_ps(xr, w0, a10);
      a11 = _mm256_fmadd_ps(xr, w1, a11);
    }
    if constexpr (R > 2) {
      xr = _mm256_broadcast_ss(x0 + 2 * ldx);
      a20 = _mm256_fmadd_ps(xr, w0, a20);
      a21 = _mm256_fmadd_ps(xr, w1, a21);
    }
    if constexpr (R > 3) {
      xr = _mm256_broadcast_ss(x0 + 3 * ldx);
      a30 = _mm256_fmadd_ps(xr, w0, a30);
      a31 = _mm256_fmadd_ps(xr, w1, a31);
    }
    if constexpr (R > 4) {
      xr = _mm256_broadcast_ss(x0 + 4 * ldx);
      a40 = _mm256_fmadd_ps(xr, w0, a40);
      a41 = _mm256_fmadd_ps(xr, w1, a41);
    }
    if constexpr (R > 5) {
      xr = _mm256_broadcast_ss(x0 + 5 * ldx);
      a50 = _mm256_fmadd_ps(xr, w0, a50);
      a51 = _mm256_fmadd_ps(xr, w1, a51);
    }
  }
  const __m256 acc[6][2] = {{a00, a01}, {a10, a11}, {a20, a21}, {a30, a31}, {a40, a41}, {a50, a51}};
  alignas(32) float tmp[kP];
  for (int r = 0; r < R; ++r) {
    if (cols == kP) {
      _mm256_storeu_ps(y + r * ldy, acc[r][0]);
      _mm256_storeu_ps(y + r * ldy + 8, acc[r][1]);
    } else {
      _mm256_store_ps(tmp, acc[r][0]);
      _mm256_store_ps(tmp + 8, acc[r][1]);
      std::memcpy(y + r * ldy, tmp, sizeof(float) * static_cast<size_t>(cols));
    }
  }
}
#endif

using BlockFn = void (*)(const float*, int64_t, int64_t, const float*, const float*, float*,
                         int64_t, int64_t);

struct Kernels {
  BlockFn fn[kRowBlock + 1] = {};
  bool avx2 = false;
};

Kernels make_kernels(bool portable) {
  Kernels k;
#ifdef COFS_PACKED_AVX2
  if (!portable) {
    __builtin_cpu_init();
    k.avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    if (k.avx2) {
      k.fn[1] = block_avx2<1>;
      k.fn[2] = block_avx2<2>;
      k.fn[3] = block_avx2<3>;
      k.fn[4] = block_avx2<4>;
      k.fn[5] = block_avx2<5>;
      k.fn[6] = block_avx2<6>;
      return k;
    }
  }
#endif
  k.fn[1] = block_portable<1>;
  k.fn[2] = block_portable<2>;
  k.fn[3] = block_portable<3>;
  k.fn[4] = block_portable<4>;
  k.fn[5] = block_portable<5>;
  k.fn[6] = block_portable<6>;
  return k;
}

const Kernels& kernels(bool portable) {
  static const Kernels fast = make_kernels(false), plain = make_kernels(true);
  return portable ? plain : fast;
}

}  // namespace

void PackedWeight::pack(const float* w, const float* b, int64_t out_features, int64_t in_features) {
  pack_strided(w, b, out_features, in_features, in_features, 1);
}

void PackedWeight::pack_strided(const float* w, const float* b, int64_t out_features,
                                int64_t in_features, int64_t stride_out, int64_t stride_in) {
  out = out_features;
  in = in_features;
  const int64_t n_panels = (out + kP - 1) / kP;
  panels.resize(static_cast<size_t>(n_panels * in * kP));
  bias.assign(static_cast<size_t>(n_panels * kP), 0.0f);
  if (b != nullptr) std::copy(b, b + out, bias.begin());
  for (int64_t p = 0; p < n_panels; ++p) {
    float* panel = panels.data() + p * in * kP;
    const int64_t cols = std::min(kP, out - p * kP);
    const float* src = w + p * kP * stride_out;
    if (stride_out == 1) {  // the panel's columns are contiguous in w: copy them row by row
      for (int64_t k = 0; k < in; ++k) {
        std::memcpy(panel + k * kP, src + k * stride_in, sizeof(float) * static_cast<size_t>(cols));
        std::fill(panel + k * kP + cols, panel + (k + 1) * kP, 0.0f);
      }
      continue;
    }
    if (cols < kP) std::fill(panel, panel + in * kP, 0.0f);
    for (int64_t c = 0; c < cols; ++c) {
      const float* row = src + c * stride_out;
      for (int64_t k = 0; k < in; ++k) panel[k * kP + c] = row[k * stride_in];
    }
  }
}

namespace {

// Panels [p0, p1) of y = x W^T + b, every row of x.
void panels_range(const Kernels& kern, const float* x, int64_t ldx, int64_t m,
                  const PackedWeight& w, float* y, int64_t ldy, int64_t p0, int64_t p1) {
  for (int64_t p = p0; p < p1; ++p) {
    const float* panel = w.panels.data() + p * w.in * kP;
    const float* bias = w.bias.data() + p * kP;
    const int64_t cols = std::min(kP, w.out - p * kP);
    for (int64_t r = 0; r < m; r += kRowBlock) {
      const int64_t rows = std::min<int64_t>(kRowBlock, m - r);
      kern.fn[rows](x + r * ldx, ldx, w.in, panel, bias, y + r * ldy + p * kP, ldy, cols);
    }
  }
}

}  // namespace

void packed_linear(const float* x, int64_t m, const PackedWeight& w, float* y, bool portable) {
  if (m <= 0 || w.out == 0) return;
  count_flops(2.0 * static_cast<double>(m) * static_cast<double>(w.in) *
              static_cast<double>(w.out));
  const Kernels& kern = kernels(portable);
  const int64_t n_panels = (w.out + kP - 1) / kP, in = w.in;
  // Panels per task: at least ~64k multiply-adds, so that small products stay on one thread.
  const int64_t grain =
      std::max<int64_t>(1, (int64_t{1} << 16) / std::max<int64_t>(1, m * in * kP));
  at::parallel_for(0, n_panels, grain, [&](int64_t p0, int64_t p1) {
    panels_range(kern, x, in, m, w, y, w.out, p0, p1);
  });
}

void packed_linear_serial(const float* x, int64_t ldx, int64_t m, const PackedWeight& w, float* y,
                          int64_t ldy) {
  if (m <= 0 || w.out == 0) return;
  panels_range(kernels(false), x, ldx, m, w, y, ldy, 0, (w.out + kP - 1) / kP);
}

bool packed_linear_uses_avx2() {
  return kernels(false).avx2;
}

}  // namespace cofs
