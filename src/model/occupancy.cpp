#include "model/occupancy.h"

#include <torch/torch.h>

#include "layout/layout.h"

namespace cofs {

namespace nn = torch::nn;

namespace {

// cfg.occupancy_frame: lo / hi of tx, tz, sx, sz, yaw, then the window half-side.
enum Frame { kTxLo, kTxHi, kTzLo, kTzHi, kSxLo, kSxHi, kSzLo, kSzHi, kYawLo, kYawHi, kSide };

// Normalised value (any shape) back to its unit, as AttrBounds::denormalize.
torch::Tensor denorm(const torch::Tensor& v, const ModelConfig& c, int lo) {
  const double l = c.occupancy_frame[static_cast<size_t>(lo)];
  const double h = c.occupancy_frame[static_cast<size_t>(lo) + 1];
  return (v.clamp(-1.0, 1.0) + 1.0) * (0.5 * (h - l)) + l;
}

}  // namespace

torch::Tensor frame_denormalize(const torch::Tensor& v, int attr, const ModelConfig& c) {
  TORCH_CHECK(c.occupancy && c.occupancy_frame.size() == kSide + 1,
              "frame_denormalize: the model has no occupancy frame");
  const int lo = attr == kTx    ? kTxLo
                 : attr == kTz  ? kTzLo
                 : attr == kSx  ? kSxLo
                 : attr == kSz  ? kSzLo
                 : attr == kYaw ? kYawLo
                                : -1;
  TORCH_CHECK(lo >= 0, "frame_denormalize: the frame has no attribute ", attr);
  return denorm(v, c, lo);
}

double frame_window_side(const ModelConfig& c) {
  TORCH_CHECK(c.occupancy && c.occupancy_frame.size() == kSide + 1,
              "frame_window_side: the model has no occupancy frame");
  return c.occupancy_frame[kSide];
}

torch::Tensor footprint_coverage(const torch::Tensor& val, const ModelConfig& c) {
  TORCH_CHECK(c.occupancy && c.occupancy_frame.size() == kSide + 1,
              "footprint_coverage: the model has no occupancy frame");
  TORCH_CHECK(val.size(-1) == kNumAttrs, "footprint_coverage: values (..., 7), got ", val.sizes());
  const int64_t m = c.mask_size;
  const double side = c.occupancy_frame[kSide], pixel = 2.0 * side / static_cast<double>(m);
  auto centres = torch::arange(m, val.options()).add(0.5).mul(pixel).sub(side);  // (m)
  auto col = [](const torch::Tensor& x) { return x.unsqueeze(-1).unsqueeze(-1); };
  auto tx = col(denorm(val.select(-1, kTx), c, kTxLo));  // (..., 1, 1)
  auto tz = col(denorm(val.select(-1, kTz), c, kTzLo));
  auto hx = col(denorm(val.select(-1, kSx), c, kSxLo).clamp_min(0.0));
  auto hz = col(denorm(val.select(-1, kSz), c, kSzLo).clamp_min(0.0));
  auto yaw = col(denorm(val.select(-1, kYaw), c, kYawLo));
  auto dx = centres.view({1, m}) - tx;  // (..., 1, m): columns are x
  auto dz = centres.view({m, 1}) - tz;  // (..., m, 1): rows are z
  auto cs = yaw.cos(), sn = yaw.sin();
  // The inverse of rotate_yaw (layout/geometry.cpp): world offset -> local axes.
  auto lx = cs * dx - sn * dz;  // (..., m, m)
  auto lz = sn * dx + cs * dz;
  auto inside = [&](const torch::Tensor& l, const torch::Tensor& h) {
    return ((h - l.abs()) / pixel + 0.5).clamp(0.0, 1.0);
  };
  return inside(lx, hx) * inside(lz, hz);  // (..., m, m)
}

torch::Tensor footprint_fit(const torch::Tensor& free, const torch::Tensor& val, int64_t grid,
                            const ModelConfig& c) {
  TORCH_CHECK(c.occupancy && c.occupancy_frame.size() == kSide + 1,
              "footprint_fit: the model has no occupancy frame");
  TORCH_CHECK(val.dim() == 2 && val.size(1) == kNumAttrs, "footprint_fit: values (N, 7), got ",
              val.sizes());
  return footprint_fit_sizes(free, denorm(val.select(1, kSx), c, kSxLo).clamp_min(0.0),
                             denorm(val.select(1, kSz), c, kSzLo).clamp_min(0.0),
                             denorm(val.select(1, kYaw), c, kYawLo), grid, c);
}

torch::Tensor footprint_fit_sizes(const torch::Tensor& free, const torch::Tensor& half_x,
                                  const torch::Tensor& half_z, const torch::Tensor& yaw_rad,
                                  int64_t grid, const ModelConfig& c) {
  TORCH_CHECK(c.occupancy && c.occupancy_frame.size() == kSide + 1,
              "footprint_fit: the model has no occupancy frame");
  const int64_t n = half_x.size(0), m = c.mask_size, g = grid;
  TORCH_CHECK(
      half_x.dim() == 1 && half_z.sizes() == half_x.sizes() && yaw_rad.sizes() == half_x.sizes(),
      "footprint_fit: half sizes and yaw (N), got ", half_x.sizes(), ", ", half_z.sizes(), ", ",
      yaw_rad.sizes());
  TORCH_CHECK(free.dim() == 4 && free.size(0) == n && free.size(1) == 1 && free.size(2) == m &&
                  free.size(3) == m,
              "footprint_fit: free floor (", n, ", 1, ", m, ", ", m, "), got ", free.sizes());
  constexpr int64_t kS = 4;  // points per footprint axis
  const double side = c.occupancy_frame[kSide];
  auto opts = free.options();
  auto cen = torch::arange(g, opts).mul(2.0).add(1.0).div(static_cast<double>(g)).sub(1.0);  // (G)
  auto cx = denorm(cen, c, kTxLo).view({1, 1, g, 1, 1});  // (1, 1, G, 1, 1): columns x
  auto cz = denorm(cen, c, kTzLo).view({1, g, 1, 1, 1});  // (1, G, 1, 1, 1): rows z
  auto u = torch::arange(kS, opts).add(0.5).mul(2.0 / static_cast<double>(kS)).sub(1.0);  // (S)
  auto hx = half_x.to(opts.dtype()).view({n, 1, 1, 1, 1});
  auto hz = half_z.to(opts.dtype()).view({n, 1, 1, 1, 1});
  auto yaw = yaw_rad.to(opts.dtype()).view({n, 1, 1, 1, 1});
  auto lx = hx * u.view({1, 1, 1, kS, 1});  // (N, 1, 1, S, 1): local x of the points
  auto lz = hz * u.view({1, 1, 1, 1, kS});  // (N, 1, 1, 1, S)
  auto cs = yaw.cos(), sn = yaw.sin();
  // rotate_yaw (layout/geometry.cpp): local -> world offset, the inverse of
  // footprint_coverage's world -> local.
  auto wx = (cx + cs * lx + sn * lz) / side;  // (N, G, G, S, S) in the mask's [-1, 1]
  auto wz = (cz - sn * lx + cs * lz) / side;
  auto points = torch::stack({wx.expand({n, g, g, kS, kS}), wz.expand({n, g, g, kS, kS})}, -1)
                    .view({n, g * g, kS * kS, 2});
  auto samples = torch::nn::functional::grid_sample(free, points,
                                                    torch::nn::functional::GridSampleFuncOptions()
                                                        .mode(torch::kBilinear)
                                                        .padding_mode(torch::kZeros)
                                                        .align_corners(false));  // (N, 1, G G, S S)
  return samples.mean(-1).view({n, 1, g, g}).add(1e-3).log();                    // (N, 1, G, G)
}

torch::Tensor class_footprint_fit(const torch::Tensor& free, const torch::Tensor& cls, int64_t grid,
                                  const ModelConfig& c) {
  TORCH_CHECK(c.occupancy && c.occupancy_frame.size() == kSide + 1,
              "class_footprint_fit: the model has no occupancy frame");
  const int64_t n = cls.size(0), k = c.n_classes, m = c.mask_size, g = grid;
  TORCH_CHECK(cls.dim() == 1, "class_footprint_fit: classes (N), got ", cls.sizes());
  TORCH_CHECK(c.class_footprints.size() == 2 * static_cast<size_t>(k),
              "class_footprint_fit: the model has no class footprints (", 2 * k, " numbers), got ",
              c.class_footprints.size());
  TORCH_CHECK(free.dim() == 4 && free.size(0) == n && free.size(1) == 1 && free.size(2) == m &&
                  free.size(3) == m,
              "class_footprint_fit: free floor (", n, ", 1, ", m, ", ", m, "), got ", free.sizes());
  const double side = c.occupancy_frame[kSide], pixel = 2.0 * side / static_cast<double>(m);
  auto opts = free.options();
  // Half sizes less half a pixel (the binary floor mask puts a wall up to that far off).
  std::vector<float> flat;  // an overhead class's is a point: its term is zero
  for (size_t i = 0; i < c.class_footprints.size(); ++i) {
    const bool overhead = !c.class_overhead.empty() && c.class_overhead[i / 2] != 0;
    flat.push_back(
        overhead ? 0.0f : static_cast<float>(std::max(0.0, c.class_footprints[i] - 0.5 * pixel)));
  }
  flat.push_back(0.0f);  // row k: a point, for classes outside [0, k)
  flat.push_back(0.0f);
  auto table = torch::tensor(flat, opts).view({k + 1, 2});  // (C + 1, 2)
  auto index = cls.to(torch::kLong).to(free.device());
  index = torch::where((index >= 0) & (index < k), index, torch::full_like(index, k));
  auto half = table.index_select(0, index);  // (N, 2): metres
  // Integral image of the occupied area (m^2): s(r, i) = area of occupied pixels in rows
  // < r and columns < i, (N, 1, m + 1, m + 1); bilinear between pixel corners it is the
  // occupied area of the rectangle from the window's corner to any point.
  auto occupied = (1.0 - free).clamp(0.0, 1.0) * (pixel * pixel);
  auto s = torch::constant_pad_nd(occupied.cumsum(2).cumsum(3), {1, 0, 1, 0}, 0.0);
  auto cen = torch::arange(g, opts).mul(2.0).add(1.0).div(static_cast<double>(g)).sub(1.0);  // (G)
  auto cx = denorm(cen, c, kTxLo).view({1, 1, g});  // (1, 1, G): columns x, metres
  auto cz = denorm(cen, c, kTzLo).view({1, g, 1});  // (1, G, 1): rows z
  // Overlap (N, G, G) of a box of half sizes (hx, hz) (N) centred at every cell with the
  // occupied floor plus everything outside the window.
  auto overlap = [&](const torch::Tensor& hx, const torch::Tensor& hz) {
    auto x0 = (cx - hx.view({n, 1, 1})).clamp(-side, side),
         x1 = (cx + hx.view({n, 1, 1})).clamp(-side, side);
    auto z0 = (cz - hz.view({n, 1, 1})).clamp(-side, side),
         z1 = (cz + hz.view({n, 1, 1})).clamp(-side, side);
    x0 = x0.expand({n, g, g});
    x1 = x1.expand({n, g, g});
    z0 = z0.expand({n, g, g});
    z1 = z1.expand({n, g, g});
    // s at the box's four corners: grid_sample over the corner lattice (align_corners).
    auto at = [&](const torch::Tensor& x, const torch::Tensor& z) {
      auto points = torch::stack({x / side, z / side}, -1).view({n, g * g, 1, 2});
      return torch::nn::functional::grid_sample(s, points,
                                                torch::nn::functional::GridSampleFuncOptions()
                                                    .mode(torch::kBilinear)
                                                    .padding_mode(torch::kBorder)
                                                    .align_corners(true))
          .view({n, g, g});
    };
    auto inside = at(x1, z1) - at(x0, z1) - at(x1, z0) + at(x0, z0);  // occupied in the window
    auto window_part = (x1 - x0) * (z1 - z0);
    auto whole = (4.0 * hx * hz).view({n, 1, 1});
    return inside.clamp_min(0.0) + (whole - window_part).clamp_min(0.0);  // (N, G, G)
  };
  auto hx = half.select(1, 0), hz = half.select(1, 1);
  auto least = torch::minimum(overlap(hx, hz), overlap(hz, hx));  // the better quarter turn
  return least.div(-kFitOverlapUnit).view({n, 1, g, g});          // (N, 1, G, G)
}

torch::Tensor occupancy_scene(const torch::Tensor& floor, const torch::Tensor& cond_val,
                              const torch::Tensor& cond_masked, const torch::Tensor& n_objects,
                              const ModelConfig& c) {
  const int64_t b = cond_val.size(0), k = cond_val.size(1), m = c.mask_size;
  TORCH_CHECK(floor.dim() == 4 && floor.size(0) == b && floor.size(1) == 1 && floor.size(2) == m &&
                  floor.size(3) == m,
              "occupancy_scene: floor (", b, ", 1, ", m, ", ", m, "), got ", floor.sizes());
  if (k == 0) return torch::cat({floor, torch::zeros_like(floor)}, 1);
  auto footprint_masked = cond_masked.select(-1, kTx) | cond_masked.select(-1, kTz) |
                          cond_masked.select(-1, kSx) | cond_masked.select(-1, kSz) |
                          cond_masked.select(-1, kYaw);  // (B, K)
  auto obj = torch::arange(k, n_objects.options()).unsqueeze(0);
  auto fixed = footprint_masked.logical_not() & (obj < n_objects.unsqueeze(1));  // (B, K)
  auto cov = footprint_coverage(cond_val, c) * fixed.to(cond_val.scalar_type()).view({b, k, 1, 1});
  auto fixed_union = std::get<0>(cov.max(1, /*keepdim=*/true));  // (B, 1, m, m)
  return torch::cat({floor, fixed_union}, 1);                    // (B, 2, m, m)
}

namespace {

// The unions of objects < j for j = j0 .. j1 from per-object coverage cov (B, j1, m, m), j1 >= 1:
// a running max over the objects, with the empty union (zeros) for j = 0. (B, j1 - j0 + 1, m, m).
torch::Tensor running_union(const torch::Tensor& cov, int64_t j0) {
  auto running = std::get<0>(cov.cummax(1));  // (B, j1, m, m): objects <= i
  if (j0 == 0) return torch::cat({torch::zeros_like(running.narrow(1, 0, 1)), running}, 1);
  return running.narrow(1, j0 - 1, running.size(1) - j0 + 1);
}

}  // namespace

torch::Tensor floor_class_table(const ModelConfig& c, float none,
                                const torch::TensorOptions& opts) {
  const int64_t k = c.n_classes;
  std::vector<float> floor_class(static_cast<size_t>(k) + 1, 1.0f);
  floor_class[static_cast<size_t>(k)] = none;
  for (int64_t i = 0; i < k && !c.class_overhead.empty(); ++i)
    floor_class[static_cast<size_t>(i)] = c.class_overhead[static_cast<size_t>(i)] ? 0.0f : 1.0f;
  return torch::tensor(floor_class, opts);  // (C + 1)
}

torch::Tensor prefix_floor_occupancy(const torch::Tensor& seq_cls, const torch::Tensor& seq_val,
                                     int64_t j0, int64_t j1, const ModelConfig& c) {
  if (c.class_overhead.empty()) return prefix_occupancy(seq_val, j0, j1, c);
  const int64_t b = seq_val.size(0), m = c.mask_size, k = c.n_classes;
  TORCH_CHECK(
      j0 >= 0 && j1 >= j0 && j1 <= seq_val.size(1) && seq_cls.size(0) == b && seq_cls.size(1) >= j1,
      "prefix_floor_occupancy: objects [", j0, ", ", j1, "] of ", seq_val.size(1), " values and ",
      seq_cls.size(1), " classes");
  if (j1 == 0) return torch::zeros({b, 1, m, m}, seq_val.options());
  auto table = floor_class_table(c, 1.0f, seq_val.options());  // (C + 1); row k: not a class
  auto cls = seq_cls.narrow(1, 0, j1).to(torch::kLong);
  cls = torch::where((cls >= 0) & (cls < k), cls, torch::full_like(cls, k));
  auto on_floor = table.index_select(0, cls.reshape({-1})).view({b, j1, 1, 1});
  return running_union(footprint_coverage(seq_val.narrow(1, 0, j1), c) * on_floor, j0);
}

torch::Tensor prefix_occupancy(const torch::Tensor& seq_val, int64_t j0, int64_t j1,
                               const ModelConfig& c) {
  const int64_t b = seq_val.size(0), m = c.mask_size;
  TORCH_CHECK(j0 >= 0 && j1 >= j0 && j1 <= seq_val.size(1), "prefix_occupancy: objects [", j0, ", ",
              j1, "] of ", seq_val.size(1));
  if (j1 == 0) return torch::zeros({b, 1, m, m}, seq_val.options());
  return running_union(footprint_coverage(seq_val.narrow(1, 0, j1), c), j0);
}

OccupancyEncoderImpl::OccupancyEncoderImpl(const ModelConfig& c) {
  auto conv = [](int64_t from, int64_t to) {
    return nn::Conv2d(nn::Conv2dOptions(from, to, 3).stride(2).padding(1));
  };
  conv1 = register_module("conv1", conv(3, 16));
  conv2 = register_module("conv2", conv(16, 32));
  conv3 = register_module("conv3", conv(32, 64));
  conv4 = register_module("conv4", conv(64, 64));
  const int64_t cells = (c.mask_size / 16) * (c.mask_size / 16);
  out = register_module("out", nn::Linear(64 * cells, c.d_model));
  torch::NoGradGuard no_grad;
  out->weight.zero_();
  out->bias.zero_();
}

torch::Tensor OccupancyEncoderImpl::forward(const torch::Tensor& x, OccupancyMaps* maps) {
  auto h1 = torch::relu(conv1(x));   // (N, 16, m / 2, m / 2)
  auto h2 = torch::relu(conv2(h1));  // (N, 32, m / 4, m / 4)
  auto h3 = torch::relu(conv3(h2));  // (N, 64, m / 8, m / 8)
  auto h = torch::relu(conv4(h3));   // (N, 64, m / 16, m / 16)
  if (maps) *maps = {x, h1, h2, h3};
  return out(h.flatten(1));  // (N, D)
}

}  // namespace cofs
