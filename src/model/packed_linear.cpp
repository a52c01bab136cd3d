#include "model/packed_linear.h"

#include <ATen/Parallel.h>
#include <immintrin.h>

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>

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
  // 8-bit rows: one row of x quantised (quantise_row_*), four outputs of it (dot4_*).
  bool (*quantise)(const float*, int64_t, int64_t, int8_t*, float*) = nullptr;
  void (*dot4)(const int8_t*, const float*, int64_t, const int8_t*, int64_t, const float*,
               const float*, float*) = nullptr;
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

// ---- 8-bit rows ------------------------------------------------------------------------
// x (in values) quantised per block of 32 for the 8-bit rows: q (in_i8, zero-padded) and
// one scale per block, t = max |x| / 127 (0 for a block below FLT_MIN, whose values
// become 0). False when x has a value that is not finite (the caller writes NaN rows).
// Both versions give the same bytes and scales: the max is exact in any order, and
// x * (127 / max) is rounded to the nearest integer, ties to even, in both.
constexpr int64_t kQ = PackedWeight::kInt8Block;

// v * (127 / max |v|) (id) to the nearest integer, ties to even, in [-127, 127]: the
// weights' and the portable activations' rounding.
int8_t quantise_value(float v, float id) {
  return static_cast<int8_t>(std::max(-127.0f, std::min(127.0f, std::nearbyint(v * id))));
}

bool quantise_row_portable(const float* x, int64_t in, int64_t in_i8, int8_t* q, float* t) {
  for (int64_t b = 0; b * kQ < in_i8; ++b) {
    const int64_t k0 = b * kQ, k1 = std::min(in, k0 + kQ);
    float mx = 0;
    for (int64_t k = k0; k < k1; ++k) {
      if (!std::isfinite(x[k])) return false;
      mx = std::max(mx, std::fabs(x[k]));
    }
    if (mx < std::numeric_limits<float>::min()) {
      t[b] = 0;
      std::fill(q + k0, q + k0 + kQ, int8_t{0});
      continue;
    }
    t[b] = mx / 127.0f;
    const float id = 127.0f / mx;
    for (int64_t k = k0; k < k0 + kQ; ++k) q[k] = k < k1 ? quantise_value(x[k], id) : int8_t{0};
  }
  return true;
}

// Four outputs c..c+3 of one quantised row: lane j of block b sums the integer products
// of values 4j..4j+3 (exact), acc_j += sum * t_b (a fused multiply-add), and then
// h = ((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7)) and y_c = fma(s_c, h, bias_c):
// the AVX2 version's order, so that both give the same floats.
void dot4_portable(const int8_t* qx, const float* t, int64_t nb, const int8_t* w, int64_t ld,
                   const float* scale, const float* bias, float* y) {
  for (int c = 0; c < 4; ++c) {
    const int8_t* wr = w + c * ld;
    float a[8] = {};
    for (int64_t b = 0; b < nb; ++b) {
      for (int j = 0; j < 8; ++j) {
        int32_t p = 0;
        for (int i = 0; i < 4; ++i) {
          const int64_t k = b * kQ + 4 * j + i;
          p += static_cast<int32_t>(qx[k]) * static_cast<int32_t>(wr[k]);
        }
        a[j] = std::fma(static_cast<float>(p), t[b], a[j]);
      }
    }
    const float h = ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]));
    y[c] = std::fma(scale[c], h, bias[c]);
  }
}

#ifdef COFS_PACKED_AVX2
__attribute__((target("avx2,fma"))) bool quantise_row_avx2(const float* x, int64_t in,
                                                           int64_t in_i8, int8_t* q, float* t) {
  const __m256 sign = _mm256_set1_ps(-0.0f), big = _mm256_set1_ps(FLT_MAX);
  alignas(32) float buf[kQ];
  for (int64_t b = 0; b * kQ < in_i8; ++b) {
    const int64_t k0 = b * kQ, k1 = std::min(in, k0 + kQ);
    const float* xb = x + k0;
    if (k1 - k0 < kQ) {  // the last, partial block: through a zero-padded copy
      std::fill(buf, buf + kQ, 0.0f);
      std::memcpy(buf, xb, sizeof(float) * static_cast<size_t>(k1 - k0));
      xb = buf;
    }
    __m256 v[4], mx = _mm256_setzero_ps();
    int finite = 0xff;
    for (int i = 0; i < 4; ++i) {
      v[i] = _mm256_loadu_ps(xb + 8 * i);
      const __m256 a = _mm256_andnot_ps(sign, v[i]);
      finite &= _mm256_movemask_ps(_mm256_cmp_ps(a, big, _CMP_LE_OQ));
      mx = _mm256_max_ps(mx, a);
    }
    if (finite != 0xff) return false;
    __m128 m4 = _mm_max_ps(_mm256_castps256_ps128(mx), _mm256_extractf128_ps(mx, 1));
    m4 = _mm_max_ps(m4, _mm_movehl_ps(m4, m4));
    m4 = _mm_max_ss(m4, _mm_shuffle_ps(m4, m4, 1));
    const float m = _mm_cvtss_f32(m4);
    if (m < std::numeric_limits<float>::min()) {
      t[b] = 0;
      std::memset(q + k0, 0, kQ);
      continue;
    }
    t[b] = m / 127.0f;
    const __m256 id = _mm256_set1_ps(127.0f / m);
    const __m256i i0 = _mm256_cvtps_epi32(_mm256_mul_ps(v[0], id));
    const __m256i i1 = _mm256_cvtps_epi32(_mm256_mul_ps(v[1], id));
    const __m256i i2 = _mm256_cvtps_epi32(_mm256_mul_ps(v[2], id));
    const __m256i i3 = _mm256_cvtps_epi32(_mm256_mul_ps(v[3], id));
    // packs work within 128-bit lanes: the dwords come out as 0 2 4 6 1 3 5 7 (in groups
    // of four values), and the permutation puts them back in order.
    const __m256i bytes =
        _mm256_packs_epi16(_mm256_packs_epi32(i0, i1), _mm256_packs_epi32(i2, i3));
    _mm256_storeu_si256(
        reinterpret_cast<__m256i*>(q + k0),
        _mm256_permutevar8x32_epi32(bytes, _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7)));
  }
  return true;
}

// The 8 lane sums of one block of 32: x (|x| in ax, signs in xb) against the row at wr.
__attribute__((target("avx2,fma"))) inline __m256 lane_sums_i8(__m256i ax, __m256i xb,
                                                               const int8_t* wr, __m256i ones) {
  const __m256i wv = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(wr));
  return _mm256_cvtepi32_ps(
      _mm256_madd_epi16(_mm256_maddubs_epi16(ax, _mm256_sign_epi8(wv, xb)), ones));
}

// dot4_portable's arithmetic: |x| (unsigned) times w with x's sign (vpsignb) in pairs of
// bytes (vpmaddubsw: at most 2 * 127 * 127, no saturation), pairs of those summed into
// 32-bit lanes (vpmaddwd), converted exactly (|sum| <= 4 * 127 * 127) and accumulated.
__attribute__((target("avx2,fma"))) void dot4_avx2(const int8_t* qx, const float* t, int64_t nb,
                                                   const int8_t* w, int64_t ld, const float* scale,
                                                   const float* bias, float* y) {
  const __m256i ones = _mm256_set1_epi16(1);
  const int8_t* w0 = w;
  const int8_t* w1 = w + ld;
  const int8_t* w2 = w + 2 * ld;
  const int8_t* w3 = w + 3 * ld;
  __m256 a0 = _mm256_setzero_ps(), a1 = a0, a2 = a0, a3 = a0;
  for (int64_t b = 0; b < nb; ++b) {
    const int64_t k = b * kQ;
    const __m256i xb = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(qx + k));
    const __m256i ax = _mm256_sign_epi8(xb, xb);
    const __m256 tb = _mm256_broadcast_ss(t + b);
    a0 = _mm256_fmadd_ps(lane_sums_i8(ax, xb, w0 + k, ones), tb, a0);
    a1 = _mm256_fmadd_ps(lane_sums_i8(ax, xb, w1 + k, ones), tb, a1);
    a2 = _mm256_fmadd_ps(lane_sums_i8(ax, xb, w2 + k, ones), tb, a2);
    a3 = _mm256_fmadd_ps(lane_sums_i8(ax, xb, w3 + k, ones), tb, a3);
  }
  // hadd pairs neighbours: s holds ((a_c0 + a_c1) + (a_c2 + a_c3)) in the low half and the
  // same of lanes 4..7 in the high half, for c = 0..3.
  const __m256 s = _mm256_hadd_ps(_mm256_hadd_ps(a0, a1), _mm256_hadd_ps(a2, a3));
  const __m128 h = _mm_add_ps(_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1));
  _mm_storeu_ps(y, _mm_fmadd_ps(_mm_loadu_ps(scale), h, _mm_loadu_ps(bias)));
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
      k.quantise = quantise_row_avx2;
      k.dot4 = dot4_avx2;
      return k;
    }
  }
#endif
  fill_portable<float>(k.fn);
  fill_portable<uint16_t>(k.fn_half);
  k.widen = widen_portable;
  k.quantise = quantise_row_portable;
  k.dot4 = dot4_portable;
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

std::atomic<bool>& int8_enabled() {
  static std::atomic<bool> enabled{false};
  return enabled;
}

std::atomic<int64_t> packs_half{0}, packs_full{0}, packs_int8{0};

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

bool packed_int8_enabled() {
  return int8_enabled().load() && kernels(false).avx2;
}

void set_packed_int8(bool enabled) {
  int8_enabled().store(enabled);
}

bool pack_int8(PackedWeight& w, const float* weights, const float* b, int64_t out_features,
               int64_t in_features) {
  w.pack_strided(weights, b, out_features, in_features, in_features, 1);  // the float panels
  const int64_t n = out_features * in_features;
  for (int64_t i = 0; i < n; ++i) {
    if (!std::isfinite(weights[i])) return false;
  }
  if (b != nullptr) {
    for (int64_t i = 0; i < out_features; ++i) {
      if (!std::isfinite(b[i])) return false;
    }
  }
  w.in_i8 = (in_features + kQ - 1) / kQ * kQ;
  const int64_t out4 = (out_features + 3) / 4 * 4;  // <= the panels' padded bias length
  w.rows_i8.assign(static_cast<size_t>(out4 * w.in_i8), int8_t{0});
  w.scale_i8.assign(static_cast<size_t>(out4), 0.0f);
  for (int64_t o = 0; o < out_features; ++o) {
    const float* row = weights + o * in_features;
    float mx = 0;
    for (int64_t k = 0; k < in_features; ++k) mx = std::max(mx, std::fabs(row[k]));
    if (mx == 0) continue;  // a zero row: scale 0, values 0
    w.scale_i8[static_cast<size_t>(o)] = mx / 127.0f;
    const float id = 127.0f / mx;
    int8_t* q = w.rows_i8.data() + o * w.in_i8;
    for (int64_t k = 0; k < in_features; ++k) q[k] = quantise_value(row[k], id);
  }
  w.int8_allowed = true;
  return true;
}

void PackedWeight::pack(const float* w, const float* b, int64_t out_features, int64_t in_features) {
  bool int8 = false;  // pack_int8 leaves the float panels packed either way
  if (packed_int8_enabled()) {
    int8 = pack_int8(*this, w, b, out_features, in_features);
  } else {
    pack_strided(w, b, out_features, in_features, in_features, 1);
  }
  int8_allowed = packed_int8_enabled();  // the settings this pack ran under (the cache's key)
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
  ++(int8 ? packs_int8 : half() ? packs_half : packs_full);
}

PackCounts packed_weight_counts() {
  return {packs_half.load(), packs_full.load(), packs_int8.load()};
}

void PackedWeight::pack_strided(const float* w, const float* b, int64_t out_features,
                                int64_t in_features, int64_t stride_out, int64_t stride_in) {
  out = out_features;
  in = in_features;
  panels_half.clear();
  half_allowed = false;
  rows_i8.clear();
  scale_i8.clear();
  in_i8 = 0;
  int8_allowed = false;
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

// y = x W^T + b on 8-bit rows: the m rows of x quantised (thread-local buffers), then the
// output groups of four split across torch's threads when `parallel`, each group's rows
// of W (4 in_i8 bytes, in L1) against every row of x.
void int8_linear(const Kernels& kern, const float* x, int64_t ldx, int64_t m, const PackedWeight& w,
                 float* y, int64_t ldy, bool parallel) {
  const int64_t ld = w.in_i8, nb = ld / kQ, groups = (w.out + 3) / 4;
  thread_local std::vector<int8_t> qx;
  thread_local std::vector<float> tx;
  thread_local std::vector<uint8_t> finite;
  qx.resize(static_cast<size_t>(m * ld));
  tx.resize(static_cast<size_t>(m * nb));
  finite.resize(static_cast<size_t>(m));
  for (int64_t r = 0; r < m; ++r) {
    finite[static_cast<size_t>(r)] =
        kern.quantise(x + r * ldx, w.in, ld, qx.data() + r * ld, tx.data() + r * nb) ? 1 : 0;
  }
  const int8_t* q = qx.data();
  const float* t = tx.data();
  const uint8_t* ok = finite.data();
  auto run = [&](int64_t g0, int64_t g1) {
    float out4[4];
    for (int64_t g = g0; g < g1; ++g) {
      const int64_t c = 4 * g, cols = std::min<int64_t>(4, w.out - c);
      for (int64_t r = 0; r < m; ++r) {
        float* yr = y + r * ldy + c;
        if (!ok[r]) {
          std::fill(yr, yr + cols, std::numeric_limits<float>::quiet_NaN());
          continue;
        }
        kern.dot4(q + r * ld, t + r * nb, nb, w.rows_i8.data() + c * ld, ld, w.scale_i8.data() + c,
                  w.bias.data() + c, out4);
        std::memcpy(yr, out4, sizeof(float) * static_cast<size_t>(cols));
      }
    }
  };
  if (!parallel) return run(0, groups);
  // Groups per task: at least ~64k multiply-adds, as the panels'.
  const int64_t grain = std::max<int64_t>(1, (int64_t{1} << 16) / std::max<int64_t>(1, m * ld * 4));
  at::parallel_for(0, groups, grain, run);
}

}  // namespace

void packed_linear(const float* x, int64_t m, const PackedWeight& w, float* y, bool portable) {
  if (m <= 0 || w.out == 0) return;
  count_flops(2.0 * static_cast<double>(m) * static_cast<double>(w.in) *
              static_cast<double>(w.out));
  const Kernels& kern = kernels(portable);
  if (w.int8() && m <= PackedWeight::kInt8MaxRows)
    return int8_linear(kern, x, w.in, m, w, y, w.out, true);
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
  if (w.int8() && m <= PackedWeight::kInt8MaxRows)
    return int8_linear(kernels(false), x, ldx, m, w, y, ldy, false);
  panels_range(kernels(false), x, ldx, m, w, y, ldy, 0, (w.out + kP - 1) / kP);
}

bool packed_linear_uses_avx2() {
  return kernels(false).avx2;
}

}  // namespace cofs
