#include "model/layers.h"

#include <torch/torch.h>

#include <cmath>
#include <limits>

namespace cofs {

namespace F = torch::nn::functional;

torch::Tensor value_encoding(const torch::Tensor& x, int64_t dims) {
  TORCH_CHECK(dims % 2 == 0, "value_encoding: dims must be even, got ", dims);
  const int64_t half = dims / 2;
  auto i = torch::arange(half, x.options().dtype(torch::kFloat));
  // sigma_i = 2 pi / 0.1^(2 i / dims) = 2 pi * 10^(2 i / dims)
  auto sigma = 2.0 * M_PI * torch::pow(10.0, 2.0 * i / static_cast<double>(dims));  // (dims/2)
  auto arg = x.to(torch::kFloat).unsqueeze(-1) * sigma;  // (..., dims/2)
  return torch::cat({torch::sin(arg), torch::cos(arg)}, -1);  // (..., dims)
}

MultiheadAttentionImpl::MultiheadAttentionImpl(int64_t d, int64_t h, double p)
    : d_model(d), n_heads(h) {
  TORCH_CHECK(d % h == 0, "MultiheadAttention: d_model ", d, " not divisible by n_heads ", h);
  in_proj_weight = register_parameter("in_proj_weight", torch::empty({3 * d, d}));
  in_proj_bias = register_parameter("in_proj_bias", torch::zeros({3 * d}));
  torch::nn::init::xavier_uniform_(in_proj_weight);
  out_proj = register_module("out_proj", torch::nn::Linear(d, d));
  torch::nn::init::zeros_(out_proj->bias);
  attn_dropout = register_module("attn_dropout", torch::nn::Dropout(p));
}

torch::Tensor MultiheadAttentionImpl::forward(const torch::Tensor& query,
                                              const torch::Tensor& key_value,
                                              const torch::Tensor& mask) {
  const int64_t b = query.size(0), tq = query.size(1), tk = key_value.size(1);
  const int64_t dh = d_model / n_heads;
  torch::Tensor q, k, v;
  if (query.is_same(key_value)) {
    auto qkv = torch::addmm(in_proj_bias, query.reshape({b * tq, d_model}), in_proj_weight.t());
    auto parts = qkv.view({b, tq, 3, n_heads, dh}).permute({2, 0, 3, 1, 4});  // (3, B, H, T, dh)
    q = parts[0];
    k = parts[1];
    v = parts[2];
  } else {
    auto wq = in_proj_weight.narrow(0, 0, d_model);
    auto bq = in_proj_bias.narrow(0, 0, d_model);
    auto wkv = in_proj_weight.narrow(0, d_model, 2 * d_model);
    auto bkv = in_proj_bias.narrow(0, d_model, 2 * d_model);
    q = torch::addmm(bq, query.reshape({b * tq, d_model}), wq.t())
            .view({b, tq, n_heads, dh})
            .transpose(1, 2);  // (B, H, Tq, dh)
    auto kv = torch::addmm(bkv, key_value.reshape({b * tk, d_model}), wkv.t())
                  .view({b, tk, 2, n_heads, dh})
                  .permute({2, 0, 3, 1, 4});  // (2, B, H, Tk, dh)
    k = kv[0];
    v = kv[1];
  }
  auto scores = torch::matmul(q, k.transpose(-2, -1)) / std::sqrt(static_cast<double>(dh));  // (B, H, Tq, Tk)
  if (mask.defined()) scores = scores + mask;
  auto attn = attn_dropout(torch::softmax(scores, -1));
  auto out = torch::matmul(attn, v).transpose(1, 2).reshape({b, tq, d_model});  // (B, Tq, D)
  return out_proj(out);
}

EncoderLayerImpl::EncoderLayerImpl(int64_t d, int64_t h, int64_t ff, double p, bool nf)
    : norm_first(nf) {
  self_attn = register_module("self_attn", MultiheadAttention(d, h, p));
  linear1 = register_module("linear1", torch::nn::Linear(d, ff));
  linear2 = register_module("linear2", torch::nn::Linear(ff, d));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  dropout = register_module("dropout", torch::nn::Dropout(p));
}

torch::Tensor EncoderLayerImpl::forward(const torch::Tensor& x, const torch::Tensor& mask) {
  auto ff = [&](const torch::Tensor& y) { return linear2(dropout(F::gelu(linear1(y)))); };
  if (norm_first) {
    auto h = norm1(x);
    auto y = x + dropout(self_attn(h, h, mask));
    return y + dropout(ff(norm2(y)));
  }
  auto y = norm1(x + dropout(self_attn(x, x, mask)));
  return norm2(y + dropout(ff(y)));
}

DecoderLayerImpl::DecoderLayerImpl(int64_t d, int64_t h, int64_t ff, double p, bool nf)
    : norm_first(nf) {
  self_attn = register_module("self_attn", MultiheadAttention(d, h, p));
  cross_attn = register_module("cross_attn", MultiheadAttention(d, h, p));
  linear1 = register_module("linear1", torch::nn::Linear(d, ff));
  linear2 = register_module("linear2", torch::nn::Linear(ff, d));
  norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  norm3 = register_module("norm3", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d})));
  dropout = register_module("dropout", torch::nn::Dropout(p));
}

torch::Tensor DecoderLayerImpl::forward(const torch::Tensor& x, const torch::Tensor& memory,
                                        const torch::Tensor& self_mask,
                                        const torch::Tensor& memory_mask) {
  auto ff = [&](const torch::Tensor& y) { return linear2(dropout(F::gelu(linear1(y)))); };
  if (norm_first) {
    auto h = norm1(x);
    auto y = x + dropout(self_attn(h, h, self_mask));
    y = y + dropout(cross_attn(norm2(y), memory, memory_mask));
    return y + dropout(ff(norm3(y)));
  }
  auto y = norm1(x + dropout(self_attn(x, x, self_mask)));
  y = norm2(y + dropout(cross_attn(y, memory, memory_mask)));
  return norm3(y + dropout(ff(y)));
}

torch::Tensor causal_mask(int64_t s, const torch::TensorOptions& opts) {
  return torch::full({s, s}, -std::numeric_limits<float>::infinity(), opts).triu(1);
}

torch::Tensor padding_mask(const torch::Tensor& is_pad, const torch::TensorOptions& opts) {
  auto m = torch::zeros(is_pad.sizes(), opts)
               .masked_fill(is_pad, -std::numeric_limits<float>::infinity());
  return m.unsqueeze(1).unsqueeze(1);  // (B, 1, 1, T)
}

}  // namespace cofs
