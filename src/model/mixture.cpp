#include "model/mixture.h"

#include <torch/torch.h>

namespace cofs {

namespace F = torch::nn::functional;

namespace {

struct Parts {
  torch::Tensor logits, means, log_scales;  // (..., M) each
};

Parts split(const torch::Tensor& params) {
  TORCH_CHECK(params.size(-1) % 3 == 0, "mixture params: last dim must be 3M, got ", params.size(-1));
  const int64_t m = params.size(-1) / 3;
  auto p = params.split(m, -1);
  return {p[0], p[1], torch::clamp_min(p[2], kMinLogScale)};
}

}  // namespace

torch::Tensor mixture_nll(const torch::Tensor& params, const torch::Tensor& x) {
  const Parts p = split(params);
  const double half_bin = 1.0 / (kMixtureBins - 1);
  auto xe = x.unsqueeze(-1);                 // (..., 1)
  auto centered = xe - p.means;              // (..., M)
  auto inv_s = torch::exp(-p.log_scales);
  auto plus_in = inv_s * (centered + half_bin);
  auto min_in = inv_s * (centered - half_bin);
  auto cdf_plus = torch::sigmoid(plus_in);
  auto cdf_min = torch::sigmoid(min_in);
  auto log_cdf_plus = plus_in - F::softplus(plus_in);   // log P(X <= x + b) for the left edge
  auto log_one_minus_cdf_min = -F::softplus(min_in);    // log P(X >= x - b) for the right edge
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
  auto edges = torch::linspace(-1.0, 1.0, bins, params.options()) ;  // bin centres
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
  return ((cdf_hi - cdf_lo) * w).sum(-1);              // (..., bins)
}

torch::Tensor mixture_sample(const torch::Tensor& params, double temperature,
                             c10::optional<at::Generator> generator) {
  const Parts p = split(params);
  const double t = std::max(temperature, 1e-4);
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
