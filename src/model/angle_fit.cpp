#include "model/angle_fit.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <vector>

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

torch::Tensor overlap_penalty(const torch::Tensor& area) {
  return (area.clamp_min(0.0) / kFitOverlapUnit).clamp_max(kAngleFitMax);  // (...)
}

torch::Tensor footprint_overlap(const torch::Tensor& occupied, const torch::Tensor& val,
                                const torch::Tensor& yaw, const ModelConfig& c) {
  const int64_t m = c.mask_size;
  TORCH_CHECK(val.dim() == 2 && val.size(1) == kNumAttrs, "footprint_overlap: values (N, 7), got ",
              val.sizes());
  const int64_t n = val.size(0);
  TORCH_CHECK(yaw.dim() == 2 && yaw.size(0) == n, "footprint_overlap: yaws (", n, ", A), got ",
              yaw.sizes());
  TORCH_CHECK(occupied.dim() == 4 && occupied.size(0) == n && occupied.size(1) == 1 &&
                  occupied.size(2) == m && occupied.size(3) == m,
              "footprint_overlap: occupancy (", n, ", 1, ", m, ", ", m, "), got ",
              occupied.sizes());
  const int64_t a = yaw.size(1), p = kOverlapPoints;
  const double side = frame_window_side(c);
  auto opts = occupied.options();
  auto col = [&](int attr) {
    return frame_denormalize(val.select(1, attr), attr, c).to(opts.dtype());
  };
  auto tx = col(kTx).view({n, 1, 1}), tz = col(kTz).view({n, 1, 1});  // (N, 1, 1)
  auto hx = col(kSx).clamp_min(0.0).view({n, 1, 1}), hz = col(kSz).clamp_min(0.0).view({n, 1, 1});
  auto y = yaw.to(opts.dtype()).unsqueeze(-1);  // (N, A, 1)
  auto sn = y.sin(), cs = y.cos();
  // Point (u, v) in [-1, 1]^2 of the footprint: centre + u hx right + v hz front, with
  // right = (cos, -sin) and front = (sin, cos) (front_direction, layout/geometry.cpp).
  auto t = torch::arange(p, opts).add(0.5).mul(2.0 / static_cast<double>(p)).sub(1.0);  // (P)
  auto u = t.repeat_interleave(p).view({1, 1, p * p}), v = t.repeat({p}).view({1, 1, p * p});
  auto lx = u * hx, lz = v * hz;              // (N, 1, P^2) m, local
  auto px = (tx + lx * cs + lz * sn) / side;  // (N, A, P^2) in the mask's [-1, 1]
  auto pz = (tz - lx * sn + lz * cs) / side;
  auto points = torch::stack({px, pz}, -1);  // (N, A, P^2, 2)
  auto f = torch::nn::functional::grid_sample(occupied.to(opts.dtype()), points,
                                              torch::nn::functional::GridSampleFuncOptions()
                                                  .mode(torch::kBilinear)
                                                  .padding_mode(torch::kZeros)
                                                  .align_corners(false));  // (N, 1, A, P^2)
  return f.squeeze(1).mean(-1) * (4.0 * hx * hz).view({n, 1});             // (N, A) m^2
}

namespace {

// The rows of a per-class table (C + 1; row C: not a class) for class ids cls (any shape, on
// the table's device), flattened: an id outside [0, C) (the end token, padding) reads row C.
torch::Tensor class_rows(const torch::Tensor& table, const torch::Tensor& cls) {
  const int64_t c = table.size(0) - 1;
  auto ids = cls.reshape({-1}).to(table.device(), torch::kLong);
  ids = torch::where((ids >= 0) & (ids < c), ids, torch::full_like(ids, c));
  return table.index_select(0, ids);  // (numel of cls)
}

}  // namespace

torch::Tensor angle_fit_floor(const torch::Tensor& floor, const torch::Tensor& seq_cls,
                              const torch::Tensor& seq_val, int64_t j0, int64_t j1,
                              const ModelConfig& c) {
  if (!c.angle_fit_overlap) return floor;  // (B, 1, m, m)
  const int64_t b = floor.size(0), n = j1 - j0 + 1, m = c.mask_size;
  TORCH_CHECK(floor.dim() == 4 && floor.size(1) == 1 && seq_val.size(0) == b,
              "angle_fit_floor: floor masks (", seq_val.size(0), ", 1, m, m), got ", floor.sizes());
  auto occ = prefix_floor_occupancy(seq_cls, seq_val, j0, j1, c).to(floor.dtype());  // (B, n, m, m)
  // Object j's own class: on the floor (1) or not (0: a ceiling class, none, past K').
  const int64_t k = c.n_classes, have = std::clamp<int64_t>(seq_cls.size(1) - j0, 0, n);
  auto table = floor_class_table(c, 0.0f, floor.options());  // (C + 1); row k: not a class
  auto cls = torch::full({b, n}, k, seq_cls.options().dtype(torch::kLong));
  if (have > 0) cls.narrow(1, 0, have).copy_(seq_cls.narrow(1, j0, have));
  auto own = class_rows(table, cls).view({b, n, 1, 1});  // (B, n, 1, 1)
  return torch::stack({floor.expand({b, n, m, m}), occ * own}, 2).reshape({b * n, 2, m, m});
}

AngleFitImpl::AngleFitImpl(const ModelConfig& cfg) : cfg_(cfg) {
  scale = register_parameter("scale", torch::ones({1}));
  gate = register_module("gate", nn::Linear(cfg.d_model, 1));
  if (cfg.angle_fit_overlap) {
    overlap_scale = register_parameter("overlap_scale", torch::ones({1}));
    overlap_gate = register_module("overlap_gate", nn::Linear(cfg.d_model, 1));
  }
  torch::NoGradGuard no_grad;
  gate->weight.zero_();
  gate->bias.zero_();
  if (overlap_gate) {
    overlap_gate->weight.zero_();
    overlap_gate->bias.zero_();
  }
}

torch::Tensor AngleFitImpl::weight(const torch::Tensor& h) {
  return scale * gate->forward(h).squeeze(-1).exp();  // (N)
}

torch::Tensor AngleFitImpl::overlap_weight(const torch::Tensor& h) {
  TORCH_CHECK(overlap_gate, "angle_fit: the model has no overlap weight (angle_fit_overlap off)");
  return overlap_scale * overlap_gate->forward(h).squeeze(-1).exp();  // (N)
}

torch::Tensor AngleFitImpl::forward(const torch::Tensor& h, const torch::Tensor& params,
                                    const torch::Tensor& floor, const torch::Tensor& val,
                                    const torch::Tensor& cls) {
  const int64_t mc = cfg_.mixture_components(), k = cfg_.n_mixtures;
  TORCH_CHECK(params.dim() == 2 && params.size(1) == 3 * mc, "angle_fit: mixture parameters (N, ",
              3 * mc, "), got ", params.sizes());
  TORCH_CHECK(h.dim() == 2 && h.size(0) == params.size(0), "angle_fit: decoder states (",
              params.size(0), ", D), got ", h.sizes());
  torch::Tensor pen, over;  // (N, k): the walls' penalty, the overlap's
  {
    torch::NoGradGuard no_grad;  // the means are read, not differentiated through
    auto yaw = frame_denormalize(params.narrow(1, mc, k).detach(), kYaw, cfg_);  // (N, k) rad
    auto v = val.detach();
    if (cfg_.angle_fit_overlap) {
      TORCH_CHECK(floor.dim() == 4 && floor.size(0) == params.size(0) && floor.size(1) == 2,
                  "angle_fit: with angle_fit_overlap the floor input is (", params.size(0),
                  ", 2, m, m) (angle_fit_floor), got ", floor.sizes());
      pen = angle_fit_penalty(wall_gaps(floor.narrow(1, 0, 1), v, yaw, cfg_));
      over = overlap_penalty(footprint_overlap(floor.narrow(1, 1, 1), v, yaw, cfg_))
                 .to(params.dtype());
    } else {
      pen = angle_fit_penalty(wall_gaps(floor, v, yaw, cfg_));
    }
    if (cfg_.angle_fit_walls == "wall_standing") {
      TORCH_CHECK(cls.defined() && cls.numel() == params.size(0),
                  "angle_fit: angle_fit_walls 'wall_standing' needs the objects' classes (",
                  params.size(0), ")");
      std::vector<float> walls(cfg_.angle_fit_wall_classes.begin(),
                               cfg_.angle_fit_wall_classes.end());
      walls.push_back(0.0f);                             // row C: no class (the end token), no wall
      auto table = torch::tensor(walls, pen.options());  // (C + 1)
      pen = pen * class_rows(table, cls).unsqueeze(1);   // (N, k)
    }
    pen = pen.to(params.dtype());
  }
  auto logits = params.narrow(1, 0, k) - weight(h).unsqueeze(1) * pen;  // (N, k)
  if (over.defined()) logits = logits - overlap_weight(h).unsqueeze(1) * over;
  return torch::cat({logits, params.narrow(1, k, 3 * mc - k)}, 1);  // (N, 3M')
}

}  // namespace cofs
