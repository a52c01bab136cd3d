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
  size_t bytes() const {
    return panels.size() * sizeof(float) + panels_half.size() * sizeof(uint16_t) +
           bias.size() * sizeof(float);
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

// How many PackedWeight::pack calls of this process kept half panels and how many float
// ones (pack_strided is not counted): the bench reports which form its layers got.
struct PackCounts {
  int64_t half = 0, full = 0;
};
PackCounts packed_weight_counts();

}  // namespace cofs
