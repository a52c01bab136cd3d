#include "model/mixture.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace cofs {

namespace F = torch::nn::functional;

namespace {

struct Parts {
  torch::Tensor logits, means, log_scales;  // (..., M) each
};

Parts split(const torch::Tensor& params) {
  TORCH_CHECK(params.size(-1) % 3 == 0, "mixture params: last dim must be 3M, got ",
              params.size(-1));
  const int64_t m = params.size(-1) / 3;
  auto p = params.split(m, -1);
  return {p[0], p[1], torch::clamp_min(p[2], kMinLogScale)};
}

}  // namespace

torch::Tensor mixture_nll(const torch::Tensor& params, const torch::Tensor& x) {
  const Parts p = split(params);
  const double half_bin = 1.0 / (kMixtureBins - 1);
  auto xe = x.unsqueeze(-1);     // (..., 1)
  auto centered = xe - p.means;  // (..., M)
  auto inv_s = torch::exp(-p.log_scales);
  auto plus_in = inv_s * (centered + half_bin);
  auto min_in = inv_s * (centered - half_bin);
  auto cdf_plus = torch::sigmoid(plus_in);
  auto cdf_min = torch::sigmoid(min_in);
  auto log_cdf_plus = plus_in - F::softplus(plus_in);  // log P(X <= x + b) for the left edge
  auto log_one_minus_cdf_min = -F::softplus(min_in);   // log P(X >= x - b) for the right edge
  auto cdf_delta = cdf_plus - cdf_min;
  auto mid_in = inv_s * centered;
  auto log_pdf_mid = mid_in - p.log_scales - 2.0 * F::softplus(mid_in);
  // Inner bins: log of the bin mass, or the density times the bin width where the mass
  // underflows float precision.
  auto log_inner = torch::where(cdf_delta > 1e-5, torch::log(torch::clamp_min(cdf_delta, 1e-12)),
                                log_pdf_mid - std::log((kMixtureBins - 1) / 2.0));
  auto log_probs = torch::where(xe < -0.999, log_cdf_plus,
                                torch::where(xe > 0.999, log_one_minus_cdf_min, log_inner));
  log_probs = log_probs + torch::log_softmax(p.logits, -1);
  return -torch::logsumexp(log_probs, -1);
}

torch::Tensor mixture_bin_probs(const torch::Tensor& params, int64_t bins) {
  const Parts p = split(params);
  auto edges = torch::linspace(-1.0, 1.0, bins, params.options());  // bin centres
  const double half_bin = 1.0 / (bins - 1);
  auto c = edges.view({bins, 1});
  std::vector<int64_t> shape(params.sizes().begin(), params.sizes().end() - 1);
  // (..., 1, M) against (bins, M)
  auto mu = p.means.unsqueeze(-2), ls = p.log_scales.unsqueeze(-2);
  auto inv_s = torch::exp(-ls);
  auto cdf_hi = torch::sigmoid(inv_s * (c + half_bin - mu));
  auto cdf_lo = torch::sigmoid(inv_s * (c - half_bin - mu));
  // First bin from -inf, last bin to +inf.
  auto idx = torch::arange(bins, params.options().dtype(torch::kLong)).view({bins, 1});
  cdf_lo = torch::where(idx == 0, torch::zeros_like(cdf_lo), cdf_lo);
  cdf_hi = torch::where(idx == bins - 1, torch::ones_like(cdf_hi), cdf_hi);
  auto w = torch::softmax(p.logits, -1).unsqueeze(-2);  // (..., 1, M)
  return ((cdf_hi - cdf_lo) * w).sum(-1);               // (..., bins)
}

namespace {

// mixture_sample for a CPU float tensor without autograd, on the host: the same random
// draws (u then v, of the same shapes, from the same generator), the same float formulas
// evaluated in the same order, without the ~25 small tensor ops (the sampler's cost per
// token at batch 1 is mostly per-op overhead).
torch::Tensor mixture_sample_host(const torch::Tensor& params, float t,
                                  c10::optional<at::Generator> generator) {
  const int64_t m = params.size(-1) / 3, rows = params.numel() / (3 * m);
  std::vector<int64_t> shape(params.sizes().begin(), params.sizes().end() - 1);
  auto pc = params.contiguous();
  shape.push_back(m);
  auto u = torch::empty(shape, pc.options()).uniform_(1e-5, 1.0 - 1e-5, generator);  // (..., M)
  shape.pop_back();
  auto v = torch::empty(shape, pc.options()).uniform_(1e-5, 1.0 - 1e-5, generator);  // (...)
  auto x = torch::empty(shape, pc.options());
  const float* pp = pc.data_ptr<float>();
  const float* up = u.data_ptr<float>();
  const float* vp = v.data_ptr<float>();
  float* xp = x.data_ptr<float>();
  for (int64_t r = 0; r < rows; ++r) {
    const float* logits = pp + r * 3 * m;
    int64_t best = 0;
    float best_score = 0;
    for (int64_t i = 0; i < m; ++i) {
      const float gumbel = -std::log(-std::log(up[r * m + i]));
      const float score = logits[i] / t + gumbel;
      if (i == 0 || score > best_score) {  // argmax: the first maximum
        best = i;
        best_score = score;
      }
    }
    const float mu = logits[m + best];
    const float ls = std::max(logits[2 * m + best], static_cast<float>(kMinLogScale));
    const float vv = vp[r];
    const float xr = mu + std::exp(ls) * t * (std::log(vv) - std::log1p(-vv));
    xp[r] = std::min(std::max(xr, -1.0f), 1.0f);
  }
  return x;
}

}  // namespace

torch::Tensor mixture_sample(const torch::Tensor& params, double temperature,
                             c10::optional<at::Generator> generator) {
  const double t = std::max(temperature, 1e-4);
  if (params.device().is_cpu() && params.scalar_type() == torch::kFloat &&
      !params.requires_grad() && params.size(-1) % 3 == 0 && params.numel() > 0) {
    return mixture_sample_host(params, static_cast<float>(t), generator);
  }
  const Parts p = split(params);
  auto u = torch::empty_like(p.logits).uniform_(1e-5, 1.0 - 1e-5, generator);
  auto gumbel = -torch::log(-torch::log(u));
  auto k = (p.logits / t + gumbel).argmax(-1, /*keepdim=*/true);  // (..., 1)
  auto mu = p.means.gather(-1, k).squeeze(-1);
  auto ls = p.log_scales.gather(-1, k).squeeze(-1);
  auto v = torch::empty_like(mu).uniform_(1e-5, 1.0 - 1e-5, generator);
  auto x = mu + torch::exp(ls) * t * (torch::log(v) - torch::log1p(-v));
  return x.clamp(-1.0, 1.0);
}

torch::Tensor mixture_mode(const torch::Tensor& params) {
  const Parts p = split(params);
  auto k = p.logits.argmax(-1, true);
  return p.means.gather(-1, k).squeeze(-1).clamp(-1.0, 1.0);
}

}  // namespace cofs
