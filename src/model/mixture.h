// Discretised mixture of logistics over [-1, 1] (PixelCNN++ / ATISS): the distribution
// of every continuous token. The last dimension of `params` (3M) is [logits (M),
// means (M), log_scales (M)]; log-scales are floored at -7; 256 bins; the edge bins
// extend to -inf / +inf so the bin probabilities sum to 1. One consistent scale,
// exp(log_scale), for the loss and for sampling.
#pragma once

#include <torch/types.h>

namespace cofs {

constexpr int kMixtureBins = 256;
constexpr double kMixtureBinWidth = 2.0 / (kMixtureBins - 1);  // of [-1, 1]
constexpr double kMinLogScale = -7.0;

// params (..., 3M), x (...) in [-1, 1] -> negative log-likelihood (...) in nats.
torch::Tensor mixture_nll(const torch::Tensor& params, const torch::Tensor& x);

// Probability of each of the `bins` bins (..., bins), for tests and for queries.
torch::Tensor mixture_bin_probs(const torch::Tensor& params, int64_t bins = kMixtureBins);

// Samples (...) in [-1, 1]: a component by Gumbel-max on logits / temperature, then
// mu + s * temperature * logit(u). `generator` may be undefined (global generator).
torch::Tensor mixture_sample(const torch::Tensor& params, double temperature,
                             c10::optional<at::Generator> generator);

// The mean of the most probable component (a point estimate, e.g. for queries).
torch::Tensor mixture_mode(const torch::Tensor& params);

}  // namespace cofs
