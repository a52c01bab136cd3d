#include "model/packed_linear.h"

#include <ATen/Parallel.h>
#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>

#include "model/flops.h"

namespace cofs {

namespace {

constexpr int64_t kP = PackedWeight::kPanel;
constexpr int kRowBlock = 6;  // rows per register block: 12 accumulators + 2 weights + 1 x

// IEEE binary16 -> float, exactly (every half is a float).
float half_to_float(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exponent = (h >> 10) & 0x1fu, mantissa = h & 0x3ffu;
  if (exponent == 0) {  // zero or subnormal: mantissa * 2^-24
    const float f = std::ldexp(static_cast<float>(mantissa), -24);
    return sign != 0 ? -f : f;
  }
  const uint32_t bits = exponent == 31 ? sign | 0x7f800000u | (mantissa << 13)
                                       : sign | ((exponent + 112) << 23) | (mantissa << 13);
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

inline float to_float(float w) {
  return w;
}
inline float to_float(uint16_t w) {
  return half_to_float(w);
}

// Rows [0, R) of x (R, in) against one panel (in, kP): y[r][c] = bias[c] + sum_k x[r][k]
// panel[k][c] for the first `cols` columns; the panel in float or in binary16 (T). The
// portable version (the compiler vectorises the inner loop at whatever the build targets).
template <int R, typename T>
void block_portable(const float* x, int64_t ldx, int64_t in, const T* panel, const float* bias,
                    float* y, int64_t ldy, int64_t cols) {
  float acc[R][kP];
  float w[kP];
  for (int r = 0; r < R; ++r) std::memcpy(acc[r], bias, sizeof(float) * kP);
  for (int64_t k = 0; k < in; ++k) {
    for (int64_t c = 0; c < kP; ++c) w[c] = to_float(panel[k * kP + c]);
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
// The 16 weights of panel row k, in two registers: loaded, or loaded and widened.
__attribute__((target("avx2,fma,f16c"))) inline void load_row(const float* panel, int64_t k,
                                                              __m256& w0, __m256& w1) {
  w0 = _mm256_loadu_ps(panel + k * kP);
  w1 = _mm256_loadu_ps(panel + k * kP + 8);
}
__attribute__((target("avx2,fma,f16c"))) inline void load_row(const uint16_t* panel, int64_t k,
                                                              __m256& w0, __m256& w1) {
  const __m256i h = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(panel + k * kP));
  w0 = _mm256_cvtph_ps(_mm256_castsi256_si128(h));
  w1 = _mm256_cvtph_ps(_mm256_extracti128_si256(h, 1));
}

// Accumulators are named variables, not arrays: GCC keeps an array of __m256 in memory
// and stores it back on every iteration (half the FMA rate). Both instantiations are
// compiled for AVX2 + FMA + F16C, and make_kernels picks them only where the CPU has all
// three.
template <int R, typename T>
__attribute__((target("avx2,fma,f16c"))) void block_avx2(const float* x, int64_t ldx, int64_t in,
                                                         const T* panel, const float* bias,
                                                         float* y, int64_t ldy, int64_t cols) {
  static_assert(R >= 1 && R <= 6, "block_avx2: 1 to 6 rows");
  const __m256 b0 = _mm256_loadu_ps(bias), b1 = _mm256_loadu_ps(bias + 8);
  __m256 a00 = b0, a01 = b1, a10 = b0, a11 = b1, a20 = b0, a21 = b1;
  __m256 a30 = b0, a31 = b1, a40 = b0, a41 = b1, a50 = b0, a51 = b1;
  const float* x0 = x;
  for (int64_t k = 0; k < in; ++k, ++x0) {
    __m256 w0, w1;
    load_row(panel, k, w0, w1);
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

// One row of x against 4 consecutive full panels (64 output columns): y[c] = bias[c] +
// sum_k x[k] panel_q[k][c]. With one row, block_avx2<1> has two accumulator chains, so
// each FMA waits for the one before it; four panels give eight independent chains (float
// panels, `once` at batch 1: 57.6 / 59.1 ms against the old kernel's 62.7 / 90.2 ms in the
// runs around them; half panels stay near 20 GB/s, bound by the widening). Each column
// still sums k in order: the results equal block_avx2<1>'s bit for bit.
template <typename T>
__attribute__((target("avx2,fma,f16c"))) void row_avx2_x4(const float* x, int64_t in,
                                                          const T* panel, const float* bias,
                                                          float* y) {
  const T* p0 = panel;
  const T* p1 = panel + in * kP;
  const T* p2 = panel + 2 * in * kP;
  const T* p3 = panel + 3 * in * kP;
  __m256 a00 = _mm256_loadu_ps(bias), a01 = _mm256_loadu_ps(bias + 8);
  __m256 a10 = _mm256_loadu_ps(bias + 16), a11 = _mm256_loadu_ps(bias + 24);
  __m256 a20 = _mm256_loadu_ps(bias + 32), a21 = _mm256_loadu_ps(bias + 40);
  __m256 a30 = _mm256_loadu_ps(bias + 48), a31 = _mm256_loadu_ps(bias + 56);
  for (int64_t k = 0; k < in; ++k) {
    const __m256 xr = _mm256_broadcast_ss(x + k);
    __m256 w0, w1;
    load_row(p0, k, w0, w1);
    a00 = _mm256_fmadd_ps(xr, w0, a00);
    a01 = _mm256_fmadd_ps(xr, w1, a01);
    load_row(p1, k, w0, w1);
    a10 = _mm256_fmadd_ps(xr, w0, a10);
    a11 = _mm256_fmadd_ps(xr, w1, a11);
    load_row(p2, k, w0, w1);
    a20 = _mm256_fmadd_ps(xr, w0, a20);
    a21 = _mm256_fmadd_ps(xr, w1, a21);
    load_row(p3, k, w0, w1);
    a30 = _mm256_fmadd_ps(xr, w0, a30);
    a31 = _mm256_fmadd_ps(xr, w1, a31);
  }
  _mm256_storeu_ps(y, a00);
  _mm256_storeu_ps(y + 8, a01);
  _mm256_storeu_ps(y + 16, a10);
  _mm256_storeu_ps(y + 24, a11);
  _mm256_storeu_ps(y + 32, a20);
  _mm256_storeu_ps(y + 40, a21);
  _mm256_storeu_ps(y + 48, a30);
  _mm256_storeu_ps(y + 56, a31);
}
#endif

template <typename T>
using BlockFn = void (*)(const float*, int64_t, int64_t, const T*, const float*, float*, int64_t,
                         int64_t);

struct Kernels {
  BlockFn<float> fn[kRowBlock + 1] = {};
  BlockFn<uint16_t> fn_half[kRowBlock + 1] = {};
  void (*widen)(const uint16_t*, size_t, float*) = nullptr;  // binary16 -> float, n values
  // One row against 4 full panels (row_avx2_x4); nullptr for the portable loop.
  void (*row4)(const float*, int64_t, const float*, const float*, float*) = nullptr;
  void (*row4_half)(const float*, int64_t, const uint16_t*, const float*, float*) = nullptr;
  bool avx2 = false;
};

void widen_portable(const uint16_t* h, size_t n, float* f) {
  for (size_t i = 0; i < n; ++i) f[i] = half_to_float(h[i]);
}

#ifdef COFS_PACKED_AVX2
__attribute__((target("avx2,fma,f16c"))) void widen_f16c(const uint16_t* h, size_t n, float* f) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8)
    _mm256_storeu_ps(f + i,
                     _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(h + i))));
  for (; i < n; ++i) f[i] = _cvtsh_ss(h[i]);
}
#endif

template <typename T>
void fill_portable(BlockFn<T>* fn) {
  fn[1] = block_portable<1, T>;
  fn[2] = block_portable<2, T>;
  fn[3] = block_portable<3, T>;
  fn[4] = block_portable<4, T>;
  fn[5] = block_portable<5, T>;
  fn[6] = block_portable<6, T>;
}

#ifdef COFS_PACKED_AVX2
template <typename T>
void fill_avx2(BlockFn<T>* fn) {
  fn[1] = block_avx2<1, T>;
  fn[2] = block_avx2<2, T>;
  fn[3] = block_avx2<3, T>;
  fn[4] = block_avx2<4, T>;
  fn[5] = block_avx2<5, T>;
  fn[6] = block_avx2<6, T>;
}
#endif

// dot_product's lanes: 16 partial sums, lane l over the indices i = l (mod 16) below the
// last multiple of 16, then the tail in order, then the lanes pairwise.
constexpr int64_t kDotLanes = 16;

float sum_lanes(float* lane) {
  for (int64_t w = kDotLanes / 2; w >= 1; w /= 2)
    for (int64_t l = 0; l < w; ++l) lane[l] += lane[l + w];
  return lane[0];
}

float dot_portable(const float* a, const float* b, int64_t n) {
  float lane[kDotLanes] = {};
  int64_t i = 0;
  for (; i + kDotLanes <= n; i += kDotLanes)
    for (int64_t l = 0; l < kDotLanes; ++l) lane[l] += a[i + l] * b[i + l];
  float tail = 0;
  for (; i < n; ++i) tail += a[i] * b[i];
  return sum_lanes(lane) + tail;
}

#ifdef COFS_PACKED_AVX2
__attribute__((target("avx2,fma"))) float dot_avx2(const float* a, const float* b, int64_t n) {
  __m256 s0 = _mm256_setzero_ps(), s1 = _mm256_setzero_ps();
  int64_t i = 0;
  for (; i + kDotLanes <= n; i += kDotLanes) {
    s0 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i), _mm256_loadu_ps(b + i), s0);
    s1 = _mm256_fmadd_ps(_mm256_loadu_ps(a + i + 8), _mm256_loadu_ps(b + i + 8), s1);
  }
  alignas(32) float lane[kDotLanes];
  _mm256_store_ps(lane, s0);
  _mm256_store_ps(lane + 8, s1);
  float tail = 0;
  for (; i < n; ++i) tail += a[i] * b[i];
  return sum_lanes(lane) + tail;
}
#endif

Kernels make_kernels(bool portable) {
  Kernels k;
#ifdef COFS_PACKED_AVX2
  if (!portable) {
    __builtin_cpu_init();
    // Every CPU with AVX2 has F16C (Intel since Ivy Bridge, AMD since Piledriver); the
    // kernel asks for all three.
    k.avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
             __builtin_cpu_supports("f16c");
    if (k.avx2) {
      fill_avx2<float>(k.fn);
      fill_avx2<uint16_t>(k.fn_half);
      k.widen = widen_f16c;
      k.row4 = row_avx2_x4<float>;
      k.row4_half = row_avx2_x4<uint16_t>;
      return k;
    }
  }
#endif
  fill_portable<float>(k.fn);
  fill_portable<uint16_t>(k.fn_half);
  k.widen = widen_portable;
  return k;
}

const Kernels& kernels(bool portable) {
  static const Kernels fast = make_kernels(false), plain = make_kernels(true);
  return portable ? plain : fast;
}

std::atomic<bool>& half_enabled() {
  static std::atomic<bool> enabled{true};
  return enabled;
}

std::atomic<int64_t> packs_half{0}, packs_full{0};

#ifdef COFS_PACKED_AVX2
// dst = src in binary16 when every value converts exactly (else false; dst partly written).
__attribute__((target("avx2,fma,f16c"))) bool to_half_exact(const float* src, size_t n,
                                                            uint16_t* dst) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 v = _mm256_loadu_ps(src + i);
    const __m128i h = _mm256_cvtps_ph(v, _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    // NaN compares unequal, so a NaN weight keeps the float panels.
    if (_mm256_movemask_ps(_mm256_cmp_ps(_mm256_cvtph_ps(h), v, _CMP_EQ_OQ)) != 0xff) return false;
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + i), h);
  }
  for (; i < n; ++i) {
    const uint16_t h = _cvtss_sh(src[i], _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
    if (!(_cvtsh_ss(h) == src[i])) return false;
    dst[i] = h;
  }
  return true;
}
#endif

}  // namespace

float dot_product(const float* a, const float* b, int64_t n, bool portable) {
#ifdef COFS_PACKED_AVX2
  if (!portable && kernels(false).avx2) return dot_avx2(a, b, n);
#endif
  (void)portable;
  return dot_portable(a, b, n);
}

bool packed_half_enabled() {
  return half_enabled().load() && kernels(false).avx2;
}

void set_packed_half(bool enabled) {
  half_enabled().store(enabled);
}

void PackedWeight::pack(const float* w, const float* b, int64_t out_features, int64_t in_features) {
  pack_strided(w, b, out_features, in_features, in_features, 1);
  half_allowed = packed_half_enabled();
#ifdef COFS_PACKED_AVX2
  if (half_allowed) {
    panels_half.resize(panels.size());
    if (to_half_exact(panels.data(), panels.size(), panels_half.data())) {
      std::vector<float>().swap(panels);
    } else {
      std::vector<uint16_t>().swap(panels_half);
    }
  }
#endif
  ++(half() ? packs_half : packs_full);
}

PackCounts packed_weight_counts() {
  return {packs_half.load(), packs_full.load()};
}

void PackedWeight::pack_strided(const float* w, const float* b, int64_t out_features,
                                int64_t in_features, int64_t stride_out, int64_t stride_in) {
  out = out_features;
  in = in_features;
  panels_half.clear();
  half_allowed = false;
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
  // Half panels: widened in registers for one row block (a decoding step, bound by reading
  // the weights), widened once into a float panel for more (bound by the FMAs: widening
  // again for every block of 6 rows cost 40% at 64 rows).
  const bool widen_in_registers = w.half() && m <= kRowBlock;
  thread_local std::vector<float> widened;
  auto float_panel = [&](int64_t p) -> const float* {  // panel p in float
    if (!w.half()) return w.panels.data() + p * w.in * kP;
    widened.resize(static_cast<size_t>(w.in * kP));
    kern.widen(w.panels_half.data() + p * w.in * kP, widened.size(), widened.data());
    return widened.data();
  };
  int64_t p = p0;
  if (m == 1 && kern.row4 != nullptr) {  // four full panels at a time
    const int64_t full_end = std::min(p1, w.out / kP);
    for (; p + 4 <= full_end; p += 4) {
      if (w.half()) {
        kern.row4_half(x, w.in, w.panels_half.data() + p * w.in * kP, w.bias.data() + p * kP,
                       y + p * kP);
      } else {
        kern.row4(x, w.in, w.panels.data() + p * w.in * kP, w.bias.data() + p * kP, y + p * kP);
      }
    }
  }
  for (; p < p1; ++p) {
    const float* bias = w.bias.data() + p * kP;
    const int64_t cols = std::min(kP, w.out - p * kP);
    const float* panel = widen_in_registers ? nullptr : float_panel(p);
    for (int64_t r = 0; r < m; r += kRowBlock) {
      const int64_t rows = std::min<int64_t>(kRowBlock, m - r);
      float* yr = y + r * ldy + p * kP;
      if (widen_in_registers) {
        kern.fn_half[rows](x + r * ldx, ldx, w.in, w.panels_half.data() + p * w.in * kP, bias, yr,
                           ldy, cols);
      } else {
        kern.fn[rows](x + r * ldx, ldx, w.in, panel, bias, yr, ldy, cols);
      }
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
