#include "model/layers.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>
#include <vector>

#include "model/attention_rows.h"
#include "model/flops.h"
#include "model/packed_linear.h"

namespace cofs {

namespace F = torch::nn::functional;

namespace {

// The generator of the calling thread's DropoutGeneratorScope (nullptr: none).
thread_local at::Generator* t_dropout_generator = nullptr;

// One 64-bit draw from the thread's scope generator, else from torch's default one.
uint64_t dropout_seed() {
  at::Generator gen =
      t_dropout_generator ? *t_dropout_generator : at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  return gen.get<at::CPUGeneratorImpl>()->random64();
}

// d(x): x times a Bernoulli(1 - p) mask divided by 1 - p, as torch::dropout. On the CPU the
// mask comes from a counter-based generator: element i keeps when splitmix64(seed + i)
// falls below (1 - p) 2^64, with one seed per call drawn from dropout_seed(). torch's CPU
// bernoulli_ draws one element at a time under the generator's lock (Debian's LibTorch has
// no MKL): about 6% of a training step of the paper network. The same seed gives the same
// mask at every thread count.
torch::Tensor drop(torch::nn::Dropout& d, const torch::Tensor& x) {
  const double p = d->options.p();
  if (!d->is_training() || p == 0.0) return x;
  if (!x.device().is_cpu() || x.scalar_type() != torch::kFloat) return d(x);
  const double keep = 1.0 - p;
  const uint64_t seed = dropout_seed();
  // keep * 2^64, as the threshold of a uniform 64-bit draw (keep < 1).
  const uint64_t threshold = static_cast<uint64_t>(std::ldexp(keep, 64));
  const float scale = static_cast<float>(1.0 / keep);
  auto noise = torch::empty(x.sizes(), x.options().requires_grad(false));  // x's shape
  float* out = noise.data_ptr<float>();
  at::parallel_for(0, noise.numel(), 1 << 15, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      uint64_t z = seed + static_cast<uint64_t>(i) * 0x9E3779B97F4A7C15ull;
      z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
      z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
      z ^= z >> 31;
      out[i] = z < threshold ? scale : 0.0f;
    }
  });
  return x * noise;
}

}  // namespace

struct DropoutGeneratorScope::Impl {
  at::Generator gen;
  at::Generator* previous = nullptr;
};

DropoutGeneratorScope::DropoutGeneratorScope(uint64_t seed) : impl_(std::make_unique<Impl>()) {
  impl_->gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  impl_->previous = t_dropout_generator;
  t_dropout_generator = &impl_->gen;
}

DropoutGeneratorScope::~DropoutGeneratorScope() {
  t_dropout_generator = impl_->previous;
}

namespace {

torch::Tensor frequencies(int64_t dims, double min_freq, const torch::TensorOptions& opts) {
  TORCH_CHECK(dims % 2 == 0, "value_encoding: dims must be even, got ", dims);
  TORCH_CHECK(min_freq > 0, "value_encoding: min_freq must be > 0, got ", min_freq);
  const int64_t half = dims / 2;
  auto i = torch::arange(half, opts.dtype(torch::kFloat));
  if (min_freq == 2.0 * M_PI || half < 2) {
    // sigma_i = 2 pi / 0.1^(2 i / dims) = 2 pi * 10^(2 i / dims)
    return 2.0 * M_PI * torch::pow(10.0, 2.0 * i / static_cast<double>(dims));
  }
  const double top =
      2.0 * M_PI * std::pow(10.0, static_cast<double>(dims - 2) / static_cast<double>(dims));
  return min_freq * torch::pow(top / min_freq, i / static_cast<double>(half - 1));
}

}  // namespace

torch::Tensor value_encoding_frequencies(int64_t dims, double min_freq) {
  return frequencies(dims, min_freq, torch::TensorOptions());
}

torch::Tensor value_encoding(const torch::Tensor& x, int64_t dims, double min_freq) {
  const auto sigma = frequencies(dims, min_freq, x.options());  // (dims/2)
  auto arg = x.to(torch::kFloat).unsqueeze(-1) * sigma;         // (..., dims/2)
  return torch::cat({torch::sin(arg), torch::cos(arg)}, -1);    // (..., dims)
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
  auto scores =
      torch::matmul(q, k.transpose(-2, -1)) / std::sqrt(static_cast<double>(dh));  // (B, H, Tq, Tk)
  if (mask.defined()) scores = scores + mask;
  auto attn = drop(attn_dropout, torch::softmax(scores, -1));
  auto out = torch::matmul(attn, v).transpose(1, 2).reshape({b, tq, d_model});  // (B, Tq, D)
  return out_proj(out);
}

torch::Tensor linear_rows(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b) {
  const int64_t in = w.size(1), out = w.size(0), rows = x.numel() / in;
  count_flops(2.0 * static_cast<double>(rows) * static_cast<double>(in) * static_cast<double>(out));
  auto sizes = x.sizes().vec();
  sizes.back() = out;
  if (rows == 1) return torch::addmv(b, w, x.reshape({in})).view(sizes);
  return torch::addmm(b, x.reshape({rows, in}), w.t()).view(sizes);
}

std::shared_ptr<const PackedWeight> PackedLinearCache::get(const torch::Tensor& w,
                                                           const torch::Tensor& b) {
  const bool packable = w.device().is_cpu() && w.scalar_type() == torch::kFloat && w.dim() == 2 &&
                        w.is_contiguous() &&
                        (!b.defined() || (b.device().is_cpu() && b.scalar_type() == torch::kFloat &&
                                          b.is_contiguous() && b.numel() == w.size(0)));
  if (!packable) return nullptr;
  const void* b_ptr = b.defined() ? b.data_ptr() : nullptr;
  const int64_t b_version = b.defined() ? static_cast<int64_t>(b._version()) : 0;
  std::lock_guard<std::mutex> lock(mu_);
  if (!packed_ || w.data_ptr() != w_ptr_ || b_ptr != b_ptr_ ||
      static_cast<int64_t>(w._version()) != w_version_ || b_version != b_version_ ||
      w.size(0) != packed_->out || w.size(1) != packed_->in ||
      packed_->half_allowed != packed_half_enabled() ||
      packed_->int8_allowed != packed_int8_enabled()) {
    auto p = std::make_shared<PackedWeight>();
    p->pack(w.data_ptr<float>(), b.defined() ? b.data_ptr<float>() : nullptr, w.size(0), w.size(1));
    packed_ = std::move(p);
    w_ptr_ = w.data_ptr();
    b_ptr_ = b_ptr;
    w_version_ = static_cast<int64_t>(w._version());
    b_version_ = b_version;
  }
  return packed_;
}

torch::Tensor linear_rows(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b,
                          PackedLinearCache& cache) {
  if (!x.device().is_cpu() || x.scalar_type() != torch::kFloat) return linear_rows(x, w, b);
  const auto packed = cache.get(w, b);
  if (!packed) return linear_rows(x, w, b);
  const int64_t in = w.size(1), out = w.size(0), rows = x.numel() / in;
  TORCH_CHECK(x.size(-1) == in, "linear_rows: input has ", x.size(-1), " features, W ", in);
  auto sizes = x.sizes().vec();
  sizes.back() = out;
  auto xc = x.contiguous();
  auto y = torch::empty(sizes, x.options());
  packed_linear(xc.data_ptr<float>(), rows, *packed, y.data_ptr<float>());
  return y;
}

void AttentionKV::append(const torch::Tensor& kv) {
  const int64_t n = length(), tn = kv.size(3), need = n + tn;
  if (!store.defined() || store.size(3) < need || store.size(1) != kv.size(1)) {
    // Room for twice the positions needed: a decoding pass grows by one position a step.
    auto grown =
        torch::empty({2, kv.size(1), kv.size(2), std::max<int64_t>(2 * need, 16), kv.size(4)},
                     kv.options());  // (2, B, H, capacity, dh)
    if (n > 0) {
      grown.select(0, 0).narrow(2, 0, n).copy_(k);
      grown.select(0, 1).narrow(2, 0, n).copy_(v);
    }
    store = grown;
  }
  store.narrow(3, n, tn).copy_(kv);
  k = store.select(0, 0).narrow(2, 0, need);  // (B, H, n + Tn, dh)
  v = store.select(0, 1).narrow(2, 0, need);
}

void AttentionKV::truncate(int64_t n) {
  if (length() <= n) return;
  k = n == 0 ? torch::Tensor() : k.narrow(2, 0, n);
  v = n == 0 ? torch::Tensor() : v.narrow(2, 0, n);
}

void AttentionKV::keep_rows(const torch::Tensor& rows) {
  const int64_t n = length();
  if (store.defined()) {
    store = store.index_select(1, rows);
    if (n > 0) {
      k = store.select(0, 0).narrow(2, 0, n);
      v = store.select(0, 1).narrow(2, 0, n);
    }
  } else if (n > 0) {
    k = k.index_select(0, rows);
    v = v.index_select(0, rows);
  }
}

namespace {

// softmax(q k^T / sqrt(dh) + mask) v for q (B, H, Tq, dh), k, v (B, H, Tk, dh), heads
// merged: (B, Tq, D) before the output projection. forward()'s arithmetic, no dropout
// (eval mode). On the CPU in float with dh contiguous, the two products run through the
// packed kernel (attention_rows.h) and only the mask and the softmax are ATen ops;
// otherwise batched matrix products over the B H heads (torch::matmul on 4-d operands
// dispatches several more ops to get there, which counts at batch 1).
torch::Tensor attention_core(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                             const torch::Tensor& mask, int64_t d_model) {
  const int64_t b = q.size(0), h = q.size(1), tq = q.size(2), tk = k.size(2), dh = q.size(3);
  count_flops(4.0 * static_cast<double>(b * h * tq) * static_cast<double>(tk * dh));
  const bool raw = q.device().is_cpu() && q.scalar_type() == torch::kFloat &&
                   k.scalar_type() == torch::kFloat && v.scalar_type() == torch::kFloat &&
                   q.stride(3) == 1 && k.stride(3) == 1 && v.stride(3) == 1 && h * dh == d_model &&
                   !q.requires_grad() && !k.requires_grad() && !v.requires_grad();
  if (raw) {
    auto strides = [](const torch::Tensor& t) {
      return HeadStrides{t.stride(0), t.stride(1), t.stride(2)};
    };
    auto scores = torch::empty({b, h, tq, tk}, q.options());  // (B, H, Tq, Tk)
    attention_scores(q.data_ptr<float>(), strides(q), k.data_ptr<float>(), strides(k), b, h, tq, tk,
                     dh, scores.data_ptr<float>());
    if (mask.defined()) scores.add_(mask);
    auto attn = torch::softmax(scores, -1).contiguous();
    auto out = torch::empty({b, tq, d_model}, q.options());  // (B, Tq, D)
    attention_values(attn.data_ptr<float>(), v.data_ptr<float>(), strides(v), b, h, tq, tk, dh,
                     out.data_ptr<float>(), d_model);
    return out;
  }
  auto scores = torch::bmm(q.reshape({b * h, tq, dh}),
                           k.reshape({b * h, tk, dh}).transpose(1, 2));  // (B H, Tq, Tk)
  scores.div_(std::sqrt(static_cast<double>(dh)));
  if (mask.defined()) scores.view({b, h, tq, tk}).add_(mask);
  auto attn = torch::softmax(scores, -1);
  return torch::bmm(attn, v.reshape({b * h, tk, dh}))
      .view({b, h, tq, dh})
      .transpose(1, 2)
      .reshape({b, tq, d_model});
}

}  // namespace

AttentionKV MultiheadAttentionImpl::project_kv(const torch::Tensor& key_value) {
  const int64_t b = key_value.size(0), tk = key_value.size(1), dh = d_model / n_heads;
  auto wkv = in_proj_weight.narrow(0, d_model, 2 * d_model);
  auto bkv = in_proj_bias.narrow(0, d_model, 2 * d_model);
  auto kv = linear_rows(key_value, wkv, bkv, pack_kv)
                .view({b, tk, 2, n_heads, dh})
                .permute({2, 0, 3, 1, 4})
                .contiguous();  // (2, B, H, Tk, dh)
  return {kv[0], kv[1], torch::Tensor()};
}

torch::Tensor MultiheadAttentionImpl::attend(const torch::Tensor& query, const AttentionKV& kv,
                                             const torch::Tensor& mask) {
  const int64_t b = query.size(0), tq = query.size(1), dh = d_model / n_heads;
  auto wq = in_proj_weight.narrow(0, 0, d_model);
  auto bq = in_proj_bias.narrow(0, 0, d_model);
  auto q = linear_rows(query, wq, bq, pack_q)
               .view({b, tq, n_heads, dh})
               .transpose(1, 2);  // (B, H, Tq, dh)
  return linear_rows(attention_core(q, kv.k, kv.v, mask, d_model), out_proj->weight, out_proj->bias,
                     pack_out);
}

torch::Tensor MultiheadAttentionImpl::self_attend_cached(const torch::Tensor& x_new,
                                                         AttentionKV& cache,
                                                         const torch::Tensor& mask,
                                                         int64_t n_query) {
  const int64_t b = x_new.size(0), tn = x_new.size(1), dh = d_model / n_heads;
  TORCH_CHECK(n_query >= 1 && n_query <= tn, "self_attend_cached: n_query ", n_query,
              " outside [1, ", tn, "]");
  torch::Tensor q, added;  // (B, H, n_query, dh), (2, B, H, Tn, dh)
  if (n_query == tn) {     // every new position queries: one fused projection, as forward()
    auto parts = linear_rows(x_new, in_proj_weight, in_proj_bias, pack_qkv)
                     .view({b, tn, 3, n_heads, dh})
                     .permute({2, 0, 3, 1, 4});  // (3, B, H, Tn, dh)
    q = parts[0];
    added = parts.narrow(0, 1, 2);
  } else {
    auto xq = x_new.narrow(1, tn - n_query, n_query);  // (B, n_query, D)
    q = linear_rows(xq, in_proj_weight.narrow(0, 0, d_model), in_proj_bias.narrow(0, 0, d_model),
                    pack_q)
            .view({b, n_query, n_heads, dh})
            .transpose(1, 2);
    added = linear_rows(x_new, in_proj_weight.narrow(0, d_model, 2 * d_model),
                        in_proj_bias.narrow(0, d_model, 2 * d_model), pack_kv)
                .view({b, tn, 2, n_heads, dh})
                .permute({2, 0, 3, 1, 4});
  }
  cache.append(added);  // (B, H, Tc + Tn, dh)
  return linear_rows(attention_core(q, cache.k, cache.v, mask, d_model), out_proj->weight,
                     out_proj->bias, pack_out);  // (B, n_query, D)
}

torch::Tensor MultiheadAttentionImpl::self_attend_eval(const torch::Tensor& x,
                                                       const torch::Tensor& mask) {
  const int64_t b = x.size(0), t = x.size(1), dh = d_model / n_heads;
  auto parts = linear_rows(x, in_proj_weight, in_proj_bias, pack_qkv)
                   .view({b, t, 3, n_heads, dh})
                   .permute({2, 0, 3, 1, 4});  // (3, B, H, T, dh)
  return linear_rows(attention_core(parts[0], parts[1], parts[2], mask, d_model), out_proj->weight,
                     out_proj->bias, pack_out);  // (B, T, D)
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
  auto ff = [&](const torch::Tensor& y) { return linear2(drop(dropout, F::gelu(linear1(y)))); };
  if (norm_first) {
    auto h = norm1(x);
    auto y = x + drop(dropout, self_attn(h, h, mask));
    return y + drop(dropout, ff(norm2(y)));
  }
  auto y = norm1(x + drop(dropout, self_attn(x, x, mask)));
  return norm2(y + drop(dropout, ff(y)));
}

namespace {

// linear2(gelu(linear1(z))) through packed weights, eval mode (no dropout): the
// feed-forward block of the encoder's and the decoder's eval paths. z (B, T, D).
torch::Tensor feed_forward_eval(const torch::Tensor& z, const torch::nn::Linear& linear1,
                                const torch::nn::Linear& linear2, PackedLinearCache& pack1,
                                PackedLinearCache& pack2) {
  auto hidden = F::gelu(linear_rows(z, linear1->weight, linear1->bias, pack1));  // (B, T, d_ff)
  return linear_rows(hidden, linear2->weight, linear2->bias, pack2);
}

}  // namespace

torch::Tensor EncoderLayerImpl::forward_eval(const torch::Tensor& x, const torch::Tensor& mask) {
  auto ff = [&](const torch::Tensor& z) {
    return feed_forward_eval(z, linear1, linear2, pack_ff1, pack_ff2);
  };
  if (norm_first) {
    auto y = self_attn->self_attend_eval(norm1(x), mask).add_(x);
    return ff(norm2(y)).add_(y);
  }
  auto y = norm1(self_attn->self_attend_eval(x, mask).add_(x));
  return norm2(ff(y).add_(y));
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
  auto ff = [&](const torch::Tensor& y) { return linear2(drop(dropout, F::gelu(linear1(y)))); };
  if (norm_first) {
    auto h = norm1(x);
    auto y = x + drop(dropout, self_attn(h, h, self_mask));
    y = y + drop(dropout, cross_attn(norm2(y), memory, memory_mask));
    return y + drop(dropout, ff(norm3(y)));
  }
  auto y = norm1(x + drop(dropout, self_attn(x, x, self_mask)));
  y = norm2(y + drop(dropout, cross_attn(y, memory, memory_mask)));
  return norm3(y + drop(dropout, ff(y)));
}

namespace {

// The one-row path of incremental decoding (refresh once / object, and the last layer of
// every step): each of the B rows has one new position, and the blocks below do on raw
// arrays what the tensor code does, one row and one head at a time, so that a decoder
// step is not a hundred small ATen ops (their dispatch cost more than the arithmetic at
// batch 1). The same arithmetic as the tensor path up to float rounding.

bool one_row_path(const torch::Tensor& x) {
  return x.device().is_cpu() && x.scalar_type() == torch::kFloat && x.dim() == 3 && x.size(1) == 1;
}

// y = LayerNorm(x) over the last dimension d, for `rows` rows; in place is fine.
void layer_norm_rows(const float* x, float* y, int64_t rows, int64_t d,
                     const torch::nn::LayerNorm& ln) {
  const float* g = ln->weight.defined() ? ln->weight.data_ptr<float>() : nullptr;
  const float* b = ln->bias.defined() ? ln->bias.data_ptr<float>() : nullptr;
  const double eps = ln->options.eps();
  for (int64_t r = 0; r < rows; ++r) {
    const float* xr = x + r * d;
    float* yr = y + r * d;
    double mean = 0, var = 0;
    for (int64_t i = 0; i < d; ++i) mean += xr[i];
    mean /= static_cast<double>(d);
    for (int64_t i = 0; i < d; ++i) var += (xr[i] - mean) * (xr[i] - mean);
    const float rstd = static_cast<float>(1.0 / std::sqrt(var / static_cast<double>(d) + eps));
    const float m = static_cast<float>(mean);
    for (int64_t i = 0; i < d; ++i) {
      const float v = (xr[i] - m) * rstd;
      yr[i] = g ? v * g[i] + (b ? b[i] : 0.0f) : v;
    }
  }
}

// One query row per batch row over keys/values k, v (B, H, T, dh) (any strides in B and
// H, contiguous rows of dh): out (B, D) = heads of softmax(q k^T / sqrt(dh) + mask) v;
// q (B, ldq) with head h at columns [h dh, (h + 1) dh); mask (B, T) additive or nullptr.
void attend_rows(const float* q, int64_t ldq, const torch::Tensor& k, const torch::Tensor& v,
                 const float* mask, int64_t b, int64_t heads, int64_t d, float* out) {
  const int64_t t = k.size(2), dh = d / heads;
  count_flops(4.0 * static_cast<double>(b * heads) * static_cast<double>(t * dh));
  TORCH_CHECK(k.stride(3) == 1 && v.stride(3) == 1 && k.stride(2) == dh && v.stride(2) == dh,
              "attend_rows: keys/values rows must be contiguous");
  const float* kp = k.data_ptr<float>();
  const float* vp = v.data_ptr<float>();
  const float scale = 1.0f / std::sqrt(static_cast<float>(dh));
  std::vector<float> p(static_cast<size_t>(t));
  for (int64_t bi = 0; bi < b; ++bi) {
    for (int64_t h = 0; h < heads; ++h) {
      const float* qh = q + bi * ldq + h * dh;
      const float* kh = kp + bi * k.stride(0) + h * k.stride(1);
      const float* vh = vp + bi * v.stride(0) + h * v.stride(1);
      float top = -std::numeric_limits<float>::infinity();
      for (int64_t j = 0; j < t; ++j) {
        const float dot = dot_product(qh, kh + j * dh, dh);
        p[static_cast<size_t>(j)] = dot * scale + (mask ? mask[bi * t + j] : 0.0f);
        top = std::max(top, p[static_cast<size_t>(j)]);
      }
      float sum = 0;
      for (int64_t j = 0; j < t; ++j) {
        p[static_cast<size_t>(j)] = std::exp(p[static_cast<size_t>(j)] - top);
        sum += p[static_cast<size_t>(j)];
      }
      float* oh = out + bi * d + h * dh;
      std::fill(oh, oh + dh, 0.0f);
      for (int64_t j = 0; j < t; ++j) {
        const float w = p[static_cast<size_t>(j)] / sum;
        for (int64_t i = 0; i < dh; ++i) oh[i] += w * vh[j * dh + i];
      }
    }
  }
}

// y (rows, out) = x W^T + b through the packed weights (rows contiguous).
void linear_raw(const float* x, int64_t rows, const torch::Tensor& w, const torch::Tensor& b,
                PackedLinearCache& cache, float* y) {
  const auto packed = cache.get(w, b);
  TORCH_CHECK(packed != nullptr, "linear_raw: weights cannot be packed");
  packed_linear(x, rows, *packed, y);
}

}  // namespace

torch::Tensor DecoderLayerImpl::self_block(const torch::Tensor& x_new, AttentionKV& cache,
                                           const torch::Tensor& mask, int64_t n_query) {
  if (one_row_path(x_new) && n_query == 1 && !mask.defined()) return self_block_row(x_new, cache);
  const int64_t tn = x_new.size(1);
  auto x_q = x_new.narrow(1, tn - n_query, n_query);  // (B, n_query, D)
  if (norm_first)
    return self_attn->self_attend_cached(norm1(x_new), cache, mask, n_query).add_(x_q);
  return norm1(self_attn->self_attend_cached(x_new, cache, mask, n_query).add_(x_q));
}

torch::Tensor DecoderLayerImpl::self_block_row(const torch::Tensor& x_new, AttentionKV& cache) {
  const int64_t b = x_new.size(0), d = self_attn->d_model, heads = self_attn->n_heads;
  const int64_t dh = d / heads;
  auto x = x_new.contiguous();  // (B, 1, D)
  auto h = norm_first ? torch::empty_like(x) : x;
  if (norm_first) layer_norm_rows(x.data_ptr<float>(), h.data_ptr<float>(), b, d, norm1);
  auto qkv = torch::empty({b, 1, 3 * d}, x.options());
  linear_raw(h.data_ptr<float>(), b, self_attn->in_proj_weight, self_attn->in_proj_bias,
             self_attn->pack_qkv, qkv.data_ptr<float>());
  cache.append(qkv.view({b, 1, 3, heads, dh}).permute({2, 0, 3, 1, 4}).narrow(0, 1, 2));
  std::vector<float> att(static_cast<size_t>(b * d));
  attend_rows(qkv.data_ptr<float>(), 3 * d, cache.k, cache.v, nullptr, b, heads, d,
              att.data());  // q: the first D columns of each qkv row
  auto y = torch::empty({b, 1, d}, x.options());
  float* yp = y.data_ptr<float>();
  linear_raw(att.data(), b, self_attn->out_proj->weight, self_attn->out_proj->bias,
             self_attn->pack_out, yp);
  const float* xp = x.data_ptr<float>();
  for (int64_t i = 0; i < b * d; ++i) yp[i] += xp[i];
  if (!norm_first) layer_norm_rows(yp, yp, b, d, norm1);
  return y;
}

torch::Tensor DecoderLayerImpl::cross_block_row(const torch::Tensor& y_in,
                                                const AttentionKV& memory_kv,
                                                const torch::Tensor& memory_mask) {
  const int64_t b = y_in.size(0), d = cross_attn->d_model, heads = cross_attn->n_heads;
  const int64_t ff = linear1->weight.size(0), t = memory_kv.k.size(2);
  auto y = y_in.contiguous();  // (B, 1, D)
  const float* yp = y.data_ptr<float>();
  torch::Tensor mask;  // (B, T') additive
  if (memory_mask.defined()) mask = memory_mask.reshape({b, t}).contiguous();
  std::vector<float> a(static_cast<size_t>(b * d)), q(static_cast<size_t>(b * d)),
      att(static_cast<size_t>(b * d));
  // Cross-attention block: z = y + attn(LN2 y) (pre-norm) or LN2(y + attn(y)).
  const float* in = yp;
  if (norm_first) {
    layer_norm_rows(yp, a.data(), b, d, norm2);
    in = a.data();
  }
  linear_raw(in, b, cross_attn->in_proj_weight.narrow(0, 0, d),
             cross_attn->in_proj_bias.narrow(0, 0, d), cross_attn->pack_q, q.data());
  attend_rows(q.data(), d, memory_kv.k, memory_kv.v,
              mask.defined() ? mask.data_ptr<float>() : nullptr, b, heads, d, att.data());
  auto out = torch::empty({b, 1, d}, y.options());
  float* z = out.data_ptr<float>();
  linear_raw(att.data(), b, cross_attn->out_proj->weight, cross_attn->out_proj->bias,
             cross_attn->pack_out, z);
  for (int64_t i = 0; i < b * d; ++i) z[i] += yp[i];
  if (!norm_first) layer_norm_rows(z, z, b, d, norm2);
  // Feed-forward block: r = z + FF(LN3 z) (pre-norm) or LN3(z + FF(z)).
  const float* zin = z;
  if (norm_first) {
    layer_norm_rows(z, a.data(), b, d, norm3);
    zin = a.data();
  }
  std::vector<float> hidden(static_cast<size_t>(b * ff));
  linear_raw(zin, b, linear1->weight, linear1->bias, pack_ff1, hidden.data());
  for (float& v : hidden) v = 0.5f * v * (1.0f + std::erf(v * static_cast<float>(M_SQRT1_2)));
  linear_raw(hidden.data(), b, linear2->weight, linear2->bias, pack_ff2, q.data());
  for (int64_t i = 0; i < b * d; ++i) z[i] += q[static_cast<size_t>(i)];
  if (!norm_first) layer_norm_rows(z, z, b, d, norm3);
  return out;
}

torch::Tensor DecoderLayerImpl::cross_block(const torch::Tensor& y, const AttentionKV& memory_kv,
                                            const torch::Tensor& memory_mask) {
  if (one_row_path(y)) return cross_block_row(y, memory_kv, memory_mask);
  auto ff = [&](const torch::Tensor& z) {
    return feed_forward_eval(z, linear1, linear2, pack_ff1, pack_ff2);
  };
  if (norm_first) {
    auto z = cross_attn->attend(norm2(y), memory_kv, memory_mask).add_(y);
    return ff(norm3(z)).add_(z);
  }
  auto z = norm2(cross_attn->attend(y, memory_kv, memory_mask).add_(y));
  return norm3(ff(z).add_(z));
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
