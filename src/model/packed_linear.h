// y = x W^T + b for a few rows x, with W packed once: the sampler's linear layers.
//
// Incremental decoding multiplies 1 to 65 rows by the same weights thousands of times.
// A BLAS GEMM packs the whole of W into its panel layout on every call, which for a few
// rows costs more than the multiplication (a decoder step right after an encoder refresh
// spent most of its time there), and a GEMV reads W row by row. Here W (out, in) is packed
// once into panels of kPanel output columns, each panel a contiguous (in, kPanel) block
// that stays in L1 while every row block of x passes over it: one pass over W per call,
// whatever the number of rows, and register-blocked FMAs (AVX2 + FMA when the CPU has
// them, a portable loop otherwise). The panels are split across torch's intra-op threads.
//
// Results equal BLAS's up to float rounding (another summation order). No torch in this
// header: the kernel works on raw float arrays.
//
// Half panels: when every weight is exactly a 16-bit float (a checkpoint written by
// `cofs strip --half`, as every shipped model is) and the CPU converts halves (F16C), the
// panels are kept in 16 bits and widened in registers. The products are bit-identical to
// the float panels' (the same values, the same summation order), and a step that is bound
// by reading the weights (one row: a decoding step) reads half the bytes.
//
// 8-bit rows (set_packed_int8, `cofs --int8`): dynamic quantisation, as PyTorch's
// quantize_dynamic does for linear layers, for the products of one or two rows (a decoding
// step of one or two layouts, bound by reading the weights). W is also stored per output
// row in int8 with one float scale (max |w| / 127); each row of x is quantised when it
// comes, per block of 32 values with one scale each; the int8 products are summed exactly
// in 32-bit integers (AVX2: vpmaddubsw + vpmaddwd) and each block's sum is scaled into a
// float accumulator. A quarter of the float panels' bytes and no widening. Products of
// more rows (the encoder, a refresh, batches) are bound by the multiply-adds and stay on
// the exact panels. Not exact: an output is off by at most sum_k (|w_k| t/2 + |x_k| s/2 +
// s t/4) for W's row scale s and x's block scale t (about 1% relative on random data); the
// AVX2 and portable kernels agree bit for bit.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

namespace cofs {

struct PackedWeight {
  static constexpr int64_t kPanel = 16;  // output columns per panel (two AVX registers)
  int64_t out = 0, in = 0;
  std::vector<float> panels;  // (ceil(out / kPanel), in, kPanel); the last panel zero-padded
  std::vector<uint16_t> panels_half;  // the same layout in IEEE binary16, used instead of
                                      // `panels` (then empty) when the weights allow it
  std::vector<float> bias;            // (out); zeros when the layer has none
  bool half_allowed = false;          // packed_half_enabled() when pack() ran
  // 8-bit rows, beside the panels, when packed_int8_enabled() at pack() and every weight
  // is finite: W[o][k] ~ scale_i8[o] * rows_i8[o * in_i8 + k], (ceil(out / 4) * 4, in_i8)
  // with in_i8 = in rounded up to 32, zero-padded. Used for products of at most
  // kInt8MaxRows rows.
  static constexpr int64_t kInt8Block = 32;   // values of x per quantisation scale
  static constexpr int64_t kInt8MaxRows = 2;  // more rows run on the panels
  std::vector<int8_t> rows_i8;
  std::vector<float> scale_i8;  // (ceil(out / 4) * 4); 0 for a zero row and the padding
  int64_t in_i8 = 0;
  bool int8_allowed = false;  // packed_int8_enabled() when pack() ran

  // Packs W (out, in) row-major and its bias (out, or nullptr); in half panels when
  // packed_half_enabled() and every weight is exactly a binary16 value.
  void pack(const float* w, const float* b, int64_t out_features, int64_t in_features);
  // Packs W with W[o][k] at w[o * stride_out + k * stride_in] (a transposed or strided
  // view: attention packs its keys, and its values transposed, this way). Reuses the
  // vectors' storage when it is large enough.
  void pack_strided(const float* w, const float* b, int64_t out_features, int64_t in_features,
                    int64_t stride_out, int64_t stride_in);
  bool empty() const { return panels.empty() && panels_half.empty(); }
  bool half() const { return !panels_half.empty(); }
  bool int8() const { return !rows_i8.empty(); }
  size_t bytes() const {
    return panels.size() * sizeof(float) + panels_half.size() * sizeof(uint16_t) + rows_i8.size() +
           scale_i8.size() * sizeof(float) + bias.size() * sizeof(float);
  }
};

// y (m, out) = x (m, in) W^T + b; x and y row-major and contiguous, not overlapping.
// `portable` forces the portable loop (tests compare the two kernels).
void packed_linear(const float* x, int64_t m, const PackedWeight& w, float* y,
                   bool portable = false);

// packed_linear with row strides (x rows ldx floats apart, y rows ldy apart), on the
// calling thread only and without counting FLOPs: for callers that split their own work
// across threads (attention_rows.h) and count it themselves.
void packed_linear_serial(const float* x, int64_t ldx, int64_t m, const PackedWeight& w, float* y,
                          int64_t ldy);

// Whether the AVX2 + FMA kernel runs on this CPU (else the portable loop).
bool packed_linear_uses_avx2();

// sum_i a[i] b[i] in 16 float lanes (AVX2 + FMA where packed_linear_uses_avx2(), else a
// portable loop with the same lanes, each a multiply then an add), the lanes summed
// pairwise at the end: the one-row attention's q . k (layers.cpp), whose single-chain
// scalar loop was 5% of a `--refresh once` profile. `portable` forces the loop (tests).
float dot_product(const float* a, const float* b, int64_t n, bool portable = false);

// Whether PackedWeight::pack may keep half panels: true by default where the CPU has F16C
// (and the AVX2 kernel runs); set_packed_half(false) keeps every panel in float (the
// bench's baseline, tests). Weights packed before a change keep their form.
bool packed_half_enabled();
void set_packed_half(bool enabled);

// Whether PackedWeight::pack adds 8-bit rows (above): false by default; true only where
// the AVX2 kernel runs (the portable loop is there for tests). Weights packed before a
// change keep their form (PackedLinearCache packs them again).
bool packed_int8_enabled();
void set_packed_int8(bool enabled);

// Packs W into float panels and 8-bit rows, whatever the global settings and the CPU (the
// 8-bit path on its own, for tests; pack() with int8 on). False when a weight is not
// finite: `w` then has the float panels only.
bool pack_int8(PackedWeight& w, const float* weights, const float* b, int64_t out_features,
               int64_t in_features);

// How many PackedWeight::pack calls of this process kept half panels, float ones and 8-bit
// rows (pack_strided is not counted): the bench reports which form its layers got.
struct PackCounts {
  int64_t half = 0, full = 0, int8 = 0;
};
PackCounts packed_weight_counts();

}  // namespace cofs
