// Building blocks of the COFS network: the sinusoidal value encoding gamma, batch-first
// multi-head attention with a fused QKV projection and additive float masks, and the
// transformer encoder/decoder layers (GELU feed-forward, post- or pre-norm).
//
// Module members are named exactly as their checkpoint keys (e.g.
// "encoder_layers.0.self_attn.in_proj_weight"); shapes are given in comments using the
// letters of model_config.h. Masks are additive floats: 0 = attend, -inf = do not.
//
// Incremental decoding (the sampler's cache): attention over precomputed keys/values,
// and the decoder layer split into its self-attention block and its cross-attention +
// feed-forward blocks. These paths compute what forward() computes for the rows they
// need (the same projections, scaling and softmax), so they agree with it up to float
// rounding (summation order: a single row is a matrix-vector product, not a GEMM);
// forward() itself is untouched. Letters: Tn new positions, Tc cached positions,
// dh = D / H.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/container/any.h>
#include <torch/nn/modules/dropout.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <memory>
#include <mutex>

namespace cofs {

struct PackedWeight;

// The layers' dropout (training) draws one seed per call from torch's default CPU generator
// and makes its mask from that seed with a counter-based generator (layers.cpp says why).
// While a scope is alive, the calls on its thread draw their seeds from a generator of its
// own, seeded with `seed`, instead: torch's default generator is shared by every thread,
// and two threads drawing from it interleave their draws by timing. For the worker
// threads of train/parallel_grad.h; scopes nest.
class DropoutGeneratorScope {
 public:
  explicit DropoutGeneratorScope(uint64_t seed);
  ~DropoutGeneratorScope();
  DropoutGeneratorScope(const DropoutGeneratorScope&) = delete;
  DropoutGeneratorScope& operator=(const DropoutGeneratorScope&) = delete;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// gamma(x) = [sin(sigma_i x), cos(sigma_i x)], i = 0 .. dims/2 - 1. With min_freq = 2 pi
// (kAtissMinFrequency): sigma_i = 2 pi / 0.1^(2 i / dims), ATISS's FixedPositionalEncoding,
// the sane reading of the paper's "128 levels" (its literal 2^k pi, k < 128, overflows
// float precision). Otherwise sigma_i runs geometrically from min_freq to ATISS's top
// frequency 2 pi 10^((dims - 2) / dims) (model_config.h says why).
// x: (...) -> (..., dims)
torch::Tensor value_encoding(const torch::Tensor& x, int64_t dims,
                             double min_freq = 6.283185307179586);
// The frequencies sigma_i (dims/2) value_encoding uses, float, on the CPU.
torch::Tensor value_encoding_frequencies(int64_t dims, double min_freq = 6.283185307179586);

// x (..., in) W^T + b for W (out, in) -> (..., out), what Linear computes up to float
// rounding; a single row is a matrix-vector product (a GEMM would pack all of W to
// multiply it with one row: every step of incremental decoding at batch 1).
torch::Tensor linear_rows(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b);

// W and b packed for packed_linear (model/packed_linear.h), kept by the layer that owns
// them and packed again when they are other tensors or were changed in place (their
// version counters): the weights of a model that trains between two samplings, or
// loads a checkpoint, are never stale. Copies start empty.
class PackedLinearCache {
 public:
  PackedLinearCache() = default;
  PackedLinearCache(const PackedLinearCache&) {}
  PackedLinearCache& operator=(const PackedLinearCache&) { return *this; }
  // The packed weights, or nullptr when packed_linear cannot take them (not float
  // tensors on the CPU, W not contiguous).
  std::shared_ptr<const PackedWeight> get(const torch::Tensor& w, const torch::Tensor& b);

 private:
  std::mutex mu_;
  std::shared_ptr<const PackedWeight> packed_;
  const void* w_ptr_ = nullptr;
  const void* b_ptr_ = nullptr;
  int64_t w_version_ = -1, b_version_ = -1;
};

// linear_rows through the packed weights of `cache` (inference paths: rows of x are few,
// the weights the same at every call); linear_rows itself where they cannot be packed.
torch::Tensor linear_rows(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b,
                          PackedLinearCache& cache);

// Keys and values of one attention layer, (B, H, T, dh) each; undefined = no positions.
// A self-attention cache grows by append(): k and v are then views of `store`, which has
// room for more positions, so that a decoding step writes one position instead of
// copying the whole cache (torch::cat) to extend it.
struct AttentionKV {
  torch::Tensor k, v;
  torch::Tensor
      store;  // (2, B, H, capacity, dh) or undefined: k = store[0][:, :, :T], v = store[1][...]

  int64_t length() const { return k.defined() ? k.size(2) : 0; }
  // Appends the keys and values kv (2, B, H, Tn, dh) after the first length() positions.
  void append(const torch::Tensor& kv);
  // Keeps the first n positions (the store stays allocated).
  void truncate(int64_t n);
  // Keeps the rows `rows` (B'') long, in that order.
  void keep_rows(const torch::Tensor& rows);
};

class MultiheadAttentionImpl : public torch::nn::Module {
 public:
  MultiheadAttentionImpl(int64_t d_model, int64_t n_heads, double dropout);
  // query (B, Tq, D), key_value (B, Tk, D); mask broadcastable to (B, H, Tq, Tk), additive,
  // or undefined. Self-attention when key_value is the same tensor as query (one fused
  // matmul). Returns (B, Tq, D).
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& key_value,
                        const torch::Tensor& mask);

  // Keys and values (B, H, T, dh) of key_value (B, T, D), as forward() projects them,
  // each contiguous (attend() then reads them as (B H, T, dh) without a copy).
  AttentionKV project_kv(const torch::Tensor& key_value);
  // Attention of query (B, Tq, D) over precomputed keys/values (B, H, Tk, dh); mask as in
  // forward(). Returns (B, Tq, D). This and self_attend_cached() are eval-mode paths (no
  // attention dropout).
  torch::Tensor attend(const torch::Tensor& query, const AttentionKV& kv,
                       const torch::Tensor& mask);
  // Self-attention of the last n_query positions of x_new (B, Tn, D) over the cached
  // positions and all of x_new; appends x_new's keys/values to `cache` (B, H, Tc, dh) ->
  // (B, H, Tc + Tn, dh). mask (n_query, Tc + Tn) additive, or undefined for none (a
  // single query at the last position needs none). Returns (B, n_query, D).
  torch::Tensor self_attend_cached(const torch::Tensor& x_new, AttentionKV& cache,
                                   const torch::Tensor& mask, int64_t n_query);
  // Self-attention of x (B, T, D) over itself, forward(x, x, mask) in eval mode (no
  // dropout) through the packed weights. Returns (B, T, D).
  torch::Tensor self_attend_eval(const torch::Tensor& x, const torch::Tensor& mask);

  int64_t d_model, n_heads;
  torch::Tensor in_proj_weight;         // "in_proj_weight" (3D, D): rows [q; k; v]
  torch::Tensor in_proj_bias;           // "in_proj_bias" (3D)
  torch::nn::Linear out_proj{nullptr};  // "out_proj" (D, D)
  torch::nn::Dropout attn_dropout{nullptr};
  // Packed rows of in_proj (all, q, k and v) and out_proj for the eval-mode paths.
  PackedLinearCache pack_qkv, pack_q, pack_kv, pack_out;
};
TORCH_MODULE(MultiheadAttention);

class EncoderLayerImpl : public torch::nn::Module {
 public:
  EncoderLayerImpl(int64_t d_model, int64_t n_heads, int64_t d_ff, double dropout, bool norm_first);
  // x (B, T, D), mask additive (B, 1, 1, T) or undefined -> (B, T, D)
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& mask);
  // forward() in eval mode without autograd (the sampler's encoder refreshes): the same
  // arithmetic through packed weights, equal up to float rounding.
  torch::Tensor forward_eval(const torch::Tensor& x, const torch::Tensor& mask);

  bool norm_first;
  MultiheadAttention self_attn{nullptr};  // "self_attn"
  torch::nn::Linear linear1{nullptr};     // "linear1" (d_ff, D)
  torch::nn::Linear linear2{nullptr};     // "linear2" (D, d_ff)
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  torch::nn::Dropout dropout{nullptr};
  PackedLinearCache pack_ff1, pack_ff2;
};
TORCH_MODULE(EncoderLayer);

class DecoderLayerImpl : public torch::nn::Module {
 public:
  DecoderLayerImpl(int64_t d_model, int64_t n_heads, int64_t d_ff, double dropout, bool norm_first);
  // x (B, S, D), memory (B, T', D); self_mask (S, S) causal; memory_mask (B, 1, 1, T')
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& memory,
                        const torch::Tensor& self_mask, const torch::Tensor& memory_mask);

  // forward() in two halves, for incremental decoding (eval mode: no dropout; the
  // residual sums are done in place on fresh tensors, the same sums). self_block: the
  // residual stream after the self-attention block, for the last n_query positions of
  // x_new (B, Tn, D), appending x_new's self-attention keys/values to `cache`; mask
  // (n_query, Tc + Tn) or undefined. Returns (B, n_query, D).
  torch::Tensor self_block(const torch::Tensor& x_new, AttentionKV& cache,
                           const torch::Tensor& mask, int64_t n_query);
  // The cross-attention block (over the memory's keys/values from
  // cross_attn->project_kv(memory)) and the feed-forward block on y (B, Tq, D); memory_mask
  // (B, 1, 1, T'). Returns (B, Tq, D).
  torch::Tensor cross_block(const torch::Tensor& y, const AttentionKV& memory_kv,
                            const torch::Tensor& memory_mask);
  // The two blocks for one new position per row (y, x_new (B, 1, D), CPU float) on raw
  // arrays: what self_block (n_query 1) and cross_block compute, without the ATen op per
  // step of the tensor code; self_block and cross_block take this path by themselves.
  torch::Tensor self_block_row(const torch::Tensor& x_new, AttentionKV& cache);
  torch::Tensor cross_block_row(const torch::Tensor& y, const AttentionKV& memory_kv,
                                const torch::Tensor& memory_mask);

  bool norm_first;
  MultiheadAttention self_attn{nullptr};   // "self_attn"
  MultiheadAttention cross_attn{nullptr};  // "cross_attn"
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};
  torch::nn::Dropout dropout{nullptr};
  PackedLinearCache pack_ff1, pack_ff2;
};
TORCH_MODULE(DecoderLayer);

// Additive causal mask (S, S): 0 on and below the diagonal, -inf above.
torch::Tensor causal_mask(int64_t s, const torch::TensorOptions& opts);
// Additive key-padding mask (B, 1, 1, T) from a bool (B, T) with true = padding.
torch::Tensor padding_mask(const torch::Tensor& is_pad, const torch::TensorOptions& opts);

}  // namespace cofs
