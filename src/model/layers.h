// Building blocks of the COFS network: the sinusoidal value encoding gamma, batch-first
// multi-head attention with a fused QKV projection and additive float masks, and the
// transformer encoder/decoder layers (GELU feed-forward, post- or pre-norm).
//
// Module members are named exactly as their checkpoint keys (e.g.
// "encoder_layers.0.self_attn.in_proj_weight"); shapes are given in comments using the
// letters of model_config.h. Masks are additive floats: 0 = attend, -inf = do not.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/container/any.h>
#include <torch/nn/modules/dropout.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

namespace cofs {

// gamma(x) = [sin(sigma_i x), cos(sigma_i x)], sigma_i = 2 pi / 0.1^(2 i / dims),
// i = 0 .. dims/2 - 1: ATISS's FixedPositionalEncoding, the sane reading of the paper's
// "128 levels" (its literal 2^k pi, k < 128, overflows float precision).
// x: (...) -> (..., dims)
torch::Tensor value_encoding(const torch::Tensor& x, int64_t dims);

class MultiheadAttentionImpl : public torch::nn::Module {
 public:
  MultiheadAttentionImpl(int64_t d_model, int64_t n_heads, double dropout);
  // query (B, Tq, D), key_value (B, Tk, D); mask broadcastable to (B, H, Tq, Tk), additive,
  // or undefined. Self-attention when key_value is the same tensor as query (one fused
  // matmul). Returns (B, Tq, D).
  torch::Tensor forward(const torch::Tensor& query, const torch::Tensor& key_value,
                        const torch::Tensor& mask);

  int64_t d_model, n_heads;
  torch::Tensor in_proj_weight;  // "in_proj_weight" (3D, D): rows [q; k; v]
  torch::Tensor in_proj_bias;    // "in_proj_bias" (3D)
  torch::nn::Linear out_proj{nullptr};  // "out_proj" (D, D)
  torch::nn::Dropout attn_dropout{nullptr};
};
TORCH_MODULE(MultiheadAttention);

class EncoderLayerImpl : public torch::nn::Module {
 public:
  EncoderLayerImpl(int64_t d_model, int64_t n_heads, int64_t d_ff, double dropout, bool norm_first);
  // x (B, T, D), mask additive (B, 1, 1, T) or undefined -> (B, T, D)
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& mask);

  bool norm_first;
  MultiheadAttention self_attn{nullptr};  // "self_attn"
  torch::nn::Linear linear1{nullptr};     // "linear1" (d_ff, D)
  torch::nn::Linear linear2{nullptr};     // "linear2" (D, d_ff)
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  torch::nn::Dropout dropout{nullptr};
};
TORCH_MODULE(EncoderLayer);

class DecoderLayerImpl : public torch::nn::Module {
 public:
  DecoderLayerImpl(int64_t d_model, int64_t n_heads, int64_t d_ff, double dropout, bool norm_first);
  // x (B, S, D), memory (B, T', D); self_mask (S, S) causal; memory_mask (B, 1, 1, T')
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& memory,
                        const torch::Tensor& self_mask, const torch::Tensor& memory_mask);

  bool norm_first;
  MultiheadAttention self_attn{nullptr};   // "self_attn"
  MultiheadAttention cross_attn{nullptr};  // "cross_attn"
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};
  torch::nn::Dropout dropout{nullptr};
};
TORCH_MODULE(DecoderLayer);

// Additive causal mask (S, S): 0 on and below the diagonal, -inf above.
torch::Tensor causal_mask(int64_t s, const torch::TensorOptions& opts);
// Additive key-padding mask (B, 1, 1, T) from a bool (B, T) with true = padding.
torch::Tensor padding_mask(const torch::Tensor& is_pad, const torch::TensorOptions& opts);

}  // namespace cofs
