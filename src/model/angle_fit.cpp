#include "model/angle_fit.h"

#include <torch/torch.h>

#include <cmath>

#include "layout/layout.h"
#include "model/occupancy.h"

namespace cofs {

namespace nn = torch::nn;

torch::Tensor wall_gaps(const torch::Tensor& floor, const torch::Tensor& val,
                        const torch::Tensor& yaw, const ModelConfig& c) {
  const int64_t m = c.mask_size;
  TORCH_CHECK(val.dim() == 2 && val.size(1) == kNumAttrs, "wall_gaps: values (N, 7), got ",
              val.sizes());
  const int64_t n = val.size(0);
  TORCH_CHECK(yaw.dim() == 2 && yaw.size(0) == n, "wall_gaps: yaws (", n, ", A), got ",
              yaw.sizes());
  TORCH_CHECK(floor.dim() == 4 && floor.size(0) > 0 && n % floor.size(0) == 0 &&
                  floor.size(1) == 1 && floor.size(2) == m && floor.size(3) == m,
              "wall_gaps: floor masks (G, 1, ", m, ", ", m, ") with G dividing ", n, ", got ",
              floor.sizes());
  const int64_t g = floor.size(0);  // object i stands on floor i / (n / g)
  const int64_t a = yaw.size(1);
  const double side = frame_window_side(c), step = side / static_cast<double>(m);  // half a pixel
  const auto steps = static_cast<int64_t>(std::ceil(2.0 * std::sqrt(2.0) * side / step));
  auto opts = floor.options();
  auto col = [&](int attr) {
    return frame_denormalize(val.select(1, attr), attr, c).to(opts.dtype());
  };
  auto tx = col(kTx).view({n, 1, 1, 1}), tz = col(kTz).view({n, 1, 1, 1});  // (N, 1, 1, 1)
  auto hx = col(kSx).clamp_min(0.0).view({n, 1, 1}), hz = col(kSz).clamp_min(0.0).view({n, 1, 1});
  auto y = yaw.to(opts.dtype()).unsqueeze(-1);  // (N, A, 1)
  auto sn = y.sin(), cs = y.cos();
  // front_direction (layout/geometry.cpp) = (sin, cos); local +x (right) = (cos, -sin).
  auto dx =
      torch::cat({-sn, sn, cs, -cs}, -1).unsqueeze(-1);  // (N, A, 4, 1): back front right left
  auto dz = torch::cat({-cs, cs, -sn, sn}, -1).unsqueeze(-1);
  auto d = torch::arange(steps, opts).add(0.5).mul(step).view({1, 1, 1, steps});  // (1, 1, 1, S)
  auto px = (tx + dx * d) / side;  // (N, A, 4, S) in the mask's [-1, 1]
  auto pz = (tz + dz * d) / side;
  auto points = torch::stack({px, pz}, -1).view({g, n / g * a * 4, steps, 2});
  auto f = nn::functional::grid_sample(floor.to(opts.dtype()), points,
                                       nn::functional::GridSampleFuncOptions()
                                           .mode(torch::kBilinear)
                                           .padding_mode(torch::kZeros)
                                           .align_corners(false));  // (G, 1, N/G A 4, S)
  // The first sample below one half (the mask's 0.5 contour: the boundary within half a pixel)
  // ends the ray. A soft product of the samples would stop a ray that runs along a wall
  // within a pixel of it, as the side rays of a wardrobe against a wall do.
  auto inside = f.ge(0.5).to(opts.dtype());
  auto reach = inside.cumprod(-1).sum(-1).mul(step).view({n, a, 4});  // (N, A, 4) m
  auto half = torch::stack({hz, hz, hx, hx}, -1).view({n, 1, 4});     // (N, 1, 4)
  return reach - half;                                                // (N, A, 4)
}

torch::Tensor angle_fit_penalty(const torch::Tensor& gaps) {
  TORCH_CHECK(gaps.dim() >= 1 && gaps.size(-1) == 4, "angle_fit_penalty: gaps (..., 4), got ",
              gaps.sizes());
  auto back = gaps.select(-1, 0);
  auto others = std::get<0>(gaps.narrow(-1, 1, 3).min(-1));  // (...)
  auto nearest = torch::minimum(back, others);
  auto p = (back - others - 0.05).clamp_min(0.0) + (-nearest).clamp_min(0.0);
  return (p / 0.1).clamp_max(kAngleFitMax);  // (...)
}

AngleFitImpl::AngleFitImpl(const ModelConfig& cfg) : cfg_(cfg) {
  scale = register_parameter("scale", torch::ones({1}));
  gate = register_module("gate", nn::Linear(cfg.d_model, 1));
  torch::NoGradGuard no_grad;
  gate->weight.zero_();
  gate->bias.zero_();
}

torch::Tensor AngleFitImpl::weight(const torch::Tensor& h) {
  return scale * gate->forward(h).squeeze(-1).exp();  // (N)
}

torch::Tensor AngleFitImpl::forward(const torch::Tensor& h, const torch::Tensor& params,
                                    const torch::Tensor& floor, const torch::Tensor& val) {
  const int64_t mc = cfg_.mixture_components(), k = cfg_.n_mixtures;
  TORCH_CHECK(params.dim() == 2 && params.size(1) == 3 * mc, "angle_fit: mixture parameters (N, ",
              3 * mc, "), got ", params.sizes());
  TORCH_CHECK(h.dim() == 2 && h.size(0) == params.size(0), "angle_fit: decoder states (",
              params.size(0), ", D), got ", h.sizes());
  torch::Tensor pen;  // (N, k)
  {
    torch::NoGradGuard no_grad;  // the means are read, not differentiated through
    auto yaw = frame_denormalize(params.narrow(1, mc, k).detach(), kYaw, cfg_);  // (N, k) rad
    pen = angle_fit_penalty(wall_gaps(floor, val.detach(), yaw, cfg_)).to(params.dtype());
  }
  auto logits = params.narrow(1, 0, k) - weight(h).unsqueeze(1) * pen;  // (N, k)
  return torch::cat({logits, params.narrow(1, k, 3 * mc - k)}, 1);      // (N, 3M')
}

}  // namespace cofs
