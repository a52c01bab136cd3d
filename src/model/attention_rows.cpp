#include "model/attention_rows.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>

#include "model/packed_linear.h"

namespace cofs {

namespace {

// Heads per task: at least ~64k multiply-adds, so that a small attention stays on one
// thread instead of paying for a fork.
int64_t head_grain(int64_t tq, int64_t tk, int64_t dh) {
  return std::max<int64_t>(1, (int64_t{1} << 16) / std::max<int64_t>(1, tq * tk * dh));
}

}  // namespace

void attention_scores(const float* q, HeadStrides sq, const float* k, HeadStrides sk, int64_t b,
                      int64_t heads, int64_t tq, int64_t tk, int64_t dh, float* scores) {
  const float scale = std::sqrt(static_cast<float>(dh));  // divided, as the reference does
  at::parallel_for(0, b * heads, head_grain(tq, tk, dh), [&](int64_t i0, int64_t i1) {
    thread_local PackedWeight keys;
    for (int64_t i = i0; i < i1; ++i) {
      const int64_t bi = i / heads, h = i % heads;
      keys.pack_strided(k + bi * sk.b + h * sk.h, nullptr, tk, dh, sk.t, 1);  // W = K (Tk, dh)
      float* s = scores + i * tq * tk;
      packed_linear_serial(q + bi * sq.b + h * sq.h, sq.t, tq, keys, s, tk);
      for (int64_t j = 0; j < tq * tk; ++j) s[j] /= scale;
    }
  });
}

void attention_values(const float* p, const float* v, HeadStrides sv, int64_t b, int64_t heads,
                      int64_t tq, int64_t tk, int64_t dh, float* out, int64_t ldo) {
  at::parallel_for(0, b * heads, head_grain(tq, tk, dh), [&](int64_t i0, int64_t i1) {
    thread_local PackedWeight values;
    for (int64_t i = i0; i < i1; ++i) {
      const int64_t bi = i / heads, h = i % heads;
      values.pack_strided(v + bi * sv.b + h * sv.h, nullptr, dh, tk, 1, sv.t);  // W = V^T (dh, Tk)
      packed_linear_serial(p + i * tq * tk, tk, tq, values, out + bi * tq * ldo + h * dh, ldo);
    }
  });
}

}  // namespace cofs
