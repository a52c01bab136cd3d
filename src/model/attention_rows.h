// The two products of scaled dot-product attention, scores = q k^T / sqrt(dh) and
// out = p v, on raw arrays through the packed kernel of packed_linear.h: the encoder's
// and the decoder's eval paths (attention_core in layers.cpp), where each head's product
// is small (up to 65 queries by 65 keys by dh = 64 for a bedroom) and a BLAS bmm spent
// more time copying its permuted operands, packing and dispatching than multiplying.
// Per head, the keys (and the values, transposed) are packed into a thread-local panel
// buffer and every query row passes over them once; heads are split across torch's
// intra-op threads. The softmax between the two stays with ATen (its vectorised exp).
//
// Results equal torch::bmm's up to float rounding (another summation order). No torch in
// this header.
#pragma once

#include <cstdint>

namespace cofs {

// Element strides of a (B, H, T, dh) operand whose dh values are contiguous.
struct HeadStrides {
  int64_t b = 0, h = 0, t = 0;
};

// scores (B, H, Tq, Tk), contiguous, = q k^T / sqrt(dh) for every batch row and head.
void attention_scores(const float* q, HeadStrides sq, const float* k, HeadStrides sk, int64_t b,
                      int64_t heads, int64_t tq, int64_t tk, int64_t dh, float* scores);

// out (B, Tq, heads dh) with rows ldo floats apart (heads merged: head h at columns
// [h dh, (h + 1) dh)) = p v, for p (B, H, Tq, Tk) contiguous.
void attention_values(const float* p, const float* v, HeadStrides sv, int64_t b, int64_t heads,
                      int64_t tq, int64_t tk, int64_t dh, float* out, int64_t ldo);

}  // namespace cofs
