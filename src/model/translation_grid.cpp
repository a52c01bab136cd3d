#include "model/translation_grid.h"

#include <torch/torch.h>

#include <cmath>

namespace cofs {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

namespace {

constexpr double kPadLogit = -1e4;

// cfg.occupancy_frame (model/occupancy.cpp): lo / hi of tx, tz, ..., the window half-side.
constexpr int kTxLo = 0, kTzLo = 2, kSide = 10;

// Normalised coordinate v in [-1, 1] of bound `lo` -> the floor mask's grid_sample
// coordinate (metres / half-side).
double to_mask(double v, const ModelConfig& c, int lo) {
  const double l = c.occupancy_frame[static_cast<size_t>(lo)];
  const double h = c.occupancy_frame[static_cast<size_t>(lo) + 1];
  return ((v + 1.0) * 0.5 * (h - l) + l) / c.occupancy_frame[kSide];
}

double frequency(int i) {
  return M_PI * 0.5 * std::pow(2.0, i);
}  // pi / 2 .. 8 pi

}  // namespace

torch::Tensor pad_mixture(const torch::Tensor& params, int64_t to) {
  const int64_t m = params.size(-1) / 3;
  TORCH_CHECK(params.size(-1) == 3 * m && m <= to, "pad_mixture: ", m, " components to ", to);
  if (m == to) return params;
  auto parts = params.split(m, -1);
  std::vector<int64_t> shape(params.sizes().begin(), params.sizes().end());
  shape.back() = to - m;
  auto fill = [&](double v) { return torch::full(shape, v, params.options()); };
  return torch::cat({parts[0], fill(kPadLogit), parts[1], fill(0.0), parts[2], fill(0.0)}, -1);
}

TranslationGridImpl::TranslationGridImpl(const ModelConfig& c)
    : grid(c.translation_grid), fit(c.translation_fit) {
  TORCH_CHECK(grid > 0 && c.occupancy, "TranslationGrid: needs translation_grid > 0 and occupancy");
  if (fit) fit_scale = register_parameter("fit_scale", torch::ones({1}));
  if (fit && c.translation_fit_footprint == "class") {
    fit_gate = register_module("fit_gate", nn::Linear(c.d_model, 1));
    torch::NoGradGuard no_grad;
    fit_gate->weight.zero_();
    fit_gate->bias.zero_();
  }
  auto one = [](int64_t from, int64_t to) { return nn::Conv2d(nn::Conv2dOptions(from, to, 1)); };
  proj0 = register_module("proj0", one(3, kChannels));
  proj1 = register_module("proj1", one(16, kChannels));
  proj2 = register_module("proj2", one(32, kChannels));
  proj3 = register_module("proj3", one(64, kChannels));
  mix = register_module("mix", one(kChannels, kChannels));
  query_x = register_module("query_x", nn::Linear(c.d_model, 3 * (kChannels + kPositional)));
  query_z = register_module("query_z", nn::Linear(c.d_model, 3 * (kChannels + kPositional)));

  const int64_t g = grid;
  std::vector<float> cen(static_cast<size_t>(g)), points,
      pe(static_cast<size_t>(kPositional * g * g));
  for (int64_t i = 0; i < g; ++i)
    cen[static_cast<size_t>(i)] =
        static_cast<float>(-1.0 + (2.0 * i + 1.0) / static_cast<double>(g));
  for (int64_t r = 0; r < g; ++r) {    // rows: z
    for (int64_t i = 0; i < g; ++i) {  // columns: x
      const double x = cen[static_cast<size_t>(i)], z = cen[static_cast<size_t>(r)];
      points.push_back(static_cast<float>(to_mask(x, c, kTxLo)));
      points.push_back(static_cast<float>(to_mask(z, c, kTzLo)));
      auto at = [&](int ch) -> float& { return pe[static_cast<size_t>((ch * g + r) * g + i)]; };
      for (int f = 0; f < kFrequencies; ++f) {
        at(f) = static_cast<float>(std::sin(frequency(f) * x));
        at(kFrequencies + f) = static_cast<float>(std::cos(frequency(f) * x));
        at(2 * kFrequencies + f) = static_cast<float>(std::sin(frequency(f) * z));
        at(3 * kFrequencies + f) = static_cast<float>(std::cos(frequency(f) * z));
      }
      at(4 * kFrequencies) = 1.0f;
    }
  }
  centres = register_buffer("centres", torch::tensor(cen));
  sample_points = register_buffer("sample_points", torch::tensor(points).view({1, g, g, 2}));
  positional = register_buffer("positional", torch::tensor(pe).view({kPositional, g, g}));
}

torch::Tensor TranslationGridImpl::cell_features(const OccupancyMaps& maps) {
  const int64_t n = maps.raster.size(0), g = grid;
  auto points = sample_points.expand({n, g, g, 2});
  auto sample = [&](const torch::Tensor& x) {  // (N, C, H, W) -> (N, C, G, G)
    return F::grid_sample(x, points,
                          F::GridSampleFuncOptions()
                              .mode(torch::kBilinear)
                              .padding_mode(torch::kZeros)
                              .align_corners(false));
  };
  // A 1x1 projection commutes with bilinear sampling (up to its bias off the window):
  // project after sampling where the map is finer than the grid, before where coarser.
  auto term = [&](const torch::Tensor& x, nn::Conv2d& proj) {
    return x.size(-1) > g ? proj(sample(x)) : sample(proj(x));
  };
  auto sum = term(maps.raster, proj0) + term(maps.c1, proj1) + term(maps.c2, proj2) +
             term(maps.c3, proj3);  // (N, C_L, G, G)
  return mix(torch::relu(sum));     // (N, C_L, G, G)
}

torch::Tensor TranslationGridImpl::fit_weight(const torch::Tensor& h) {
  TORCH_CHECK(fit, "fit_weight: the grid has no fit term");
  if (!fit_gate) return fit_scale.expand({h.size(0)});     // (N)
  return fit_scale * torch::exp(fit_gate(h).squeeze(-1));  // (N)
}

torch::Tensor TranslationGridImpl::tx_params(const torch::Tensor& h, const torch::Tensor& cells) {
  const int64_t n = h.size(0), g = grid, cl = kChannels, cp = kPositional;
  const int64_t ch = cl + (fit ? 1 : 0);
  TORCH_CHECK(cells.dim() == 4 && cells.size(0) == n && cells.size(1) == ch && cells.size(2) == g,
              "tx_params: cell features (", n, ", ", ch, ", ", g, ", ", g, "), got ",
              cells.sizes());
  auto q = query_x(h).view({n, 3, cl + cp});  // (N, 3, C)
  auto s = torch::bmm(q.narrow(2, 0, cl), cells.narrow(1, 0, cl).reshape({n, cl, g * g})) +
           torch::matmul(q.narrow(2, cl, cp), positional.view({cp, g * g}));  // (N, 3, G G)
  s = s.view({n, 3, g, g});                                                   // rows z, columns x
  auto logits = s.select(1, 0);                                               // (N, G, G)
  if (fit) logits = logits + fit_weight(h).view({n, 1, 1}) * cells.select(1, cl);  // + w fit
  auto post = torch::softmax(logits, 1);            // over the rows of each column
  auto offset = (post * s.select(1, 1)).sum(1);     // (N, G)
  auto raw_scale = (post * s.select(1, 2)).sum(1);  // (N, G)
  const double w = 2.0 / static_cast<double>(g);
  auto means = centres.unsqueeze(0) + 0.5 * w * torch::tanh(offset);
  auto log_scales = std::log(w) - F::softplus(raw_scale);
  return torch::cat({torch::logsumexp(logits, 1), means, log_scales}, -1);  // (N, 3G)
}

torch::Tensor TranslationGridImpl::tz_params(const torch::Tensor& h, const torch::Tensor& cells,
                                             const torch::Tensor& tx) {
  const int64_t n = h.size(0), g = grid, cl = kChannels, cp = kPositional;
  const int64_t ch = cl + (fit ? 1 : 0);
  TORCH_CHECK(cells.dim() == 4 && cells.size(0) == n && cells.size(1) == ch && cells.size(2) == g,
              "tz_params: cell features (", n, ", ", ch, ", ", g, ", ", g, "), got ",
              cells.sizes());
  TORCH_CHECK(tx.dim() == 1 && tx.size(0) == n, "tz_params: tx (", n, "), got ", tx.sizes());
  auto x = tx.clamp(-1.0, 1.0).to(cells.scalar_type());
  // The column at tx, bilinear between the columns' centres (the cells' own frame).
  auto points =
      torch::stack({x.view({n, 1}).expand({n, g}), centres.view({1, g}).expand({n, g})}, -1)
          .view({n, g, 1, 2});
  auto column = F::grid_sample(cells, points,
                               F::GridSampleFuncOptions()
                                   .mode(torch::kBilinear)
                                   .padding_mode(torch::kBorder)
                                   .align_corners(false))
                    .view({n, ch, g});  // (N, C_L + fit, G)
  std::vector<torch::Tensor> pe;
  for (int f = 0; f < kFrequencies; ++f) pe.push_back(torch::sin(frequency(f) * x));
  for (int f = 0; f < kFrequencies; ++f) pe.push_back(torch::cos(frequency(f) * x));
  auto pe_x = torch::stack(pe, 1).unsqueeze(-1).expand({n, 2 * kFrequencies, g});  // (N, 10, G)
  auto pe_z = positional.narrow(0, 2 * kFrequencies, 2 * kFrequencies)
                  .select(2, 0)
                  .unsqueeze(0)
                  .expand({n, 2 * kFrequencies, g});  // (N, 10, G): rows' z
  auto pe_col =
      torch::cat({pe_x, pe_z, torch::ones({n, 1, g}, cells.options())}, 1);  // (N, C_P, G)
  auto q = query_z(h).view({n, 3, cl + cp});                                 // (N, 3, C)
  auto s = torch::bmm(q.narrow(2, 0, cl), column.narrow(1, 0, cl)) +
           torch::bmm(q.narrow(2, cl, cp), pe_col);  // (N, 3, G)
  const double w = 2.0 / static_cast<double>(g);
  auto means = centres.unsqueeze(0) + 0.5 * w * torch::tanh(s.select(1, 1));
  auto log_scales = std::log(w) - F::softplus(s.select(1, 2));
  auto logits = s.select(1, 0);                                                  // (N, G)
  if (fit) logits = logits + fit_weight(h).view({n, 1}) * column.select(1, cl);  // + w fit
  return torch::cat({logits, means, log_scales}, -1);                            // (N, 3G)
}

}  // namespace cofs
