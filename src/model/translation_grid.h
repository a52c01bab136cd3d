// Spatial translation head (beyond the paper; docs/quality.md, session 14). The paper
// draws tx and tz from logistic mixtures whose means a decoder state must compute: to put
// a nightstand beside a bed and not on it, the decoder must rebuild the bed's footprint
// from five tokens and do the arithmetic in its attention, and the shipped models have not
// learnt to (half their raw bedrooms collide). With cfg.translation_grid = G, tx and tz
// are instead mixtures of G logistic components, one per cell of a G x G grid over the
// normalised (tx, tz) square, whose weights are a bilinear form of the decoder state and
// per-cell features of the occupancy raster (model/occupancy.h: floor, objects 0..j-1,
// C's fixed footprints) at that cell. "Occupied" or "off the floor" then maps to
// "unlikely" in one layer, as in the location module of Ritchie et al. 2019 (a
// per-pixel categorical over a top-down image of the room).
//   tx: weight of column i = logsumexp over rows r of the cell logits l(r, i); the
//       component's mean is the column's centre plus a bounded offset, both offset and
//       log-scale read from the cells of the column (weighted by l's posterior over r).
//   tz: given tx (read before tz in every attribute order), the cells of the column at tx
//       (bilinear between columns) give the logits, offsets and log-scales over rows.
// With cfg.translation_fit the cells carry one more channel, the fit term (model/occupancy.h:
// log(fit) of footprint_fit, or class_footprint_fit's overlap), and every cell logit gets
// fit_scale times it (with the class footprint, times exp(fit_gate(h)) too).
// Components stay logistics over [-1, 1], so the loss, sampling, bin probabilities and
// queries (model/mixture.h) are unchanged; the other attributes keep their MLP heads, and
// every head's parameters are padded to cfg.mixture_components() components.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "model/model_config.h"

namespace cofs {

// The occupancy CNN's inputs and hidden maps for N rasters, in the floor mask's frame
// (OccupancyEncoderImpl::forward fills it).
struct OccupancyMaps {
  torch::Tensor raster;  // (N, 3, m, m)
  torch::Tensor c1;      // (N, 16, m / 2, m / 2)
  torch::Tensor c2;      // (N, 32, m / 4, m / 4)
  torch::Tensor c3;      // (N, 64, m / 8, m / 8)
};

// Mixture parameters (..., 3 m) padded to (..., 3 to) components: the extra components
// get logit -1e4 (never drawn, no mass), mean 0 and log-scale 0.
torch::Tensor pad_mixture(const torch::Tensor& params, int64_t to);

class TranslationGridImpl : public torch::nn::Module {
 public:
  static constexpr int kChannels = 32;  // C_L: learnt features per cell
  static constexpr int kFrequencies = 5;
  static constexpr int kPositional = 4 * kFrequencies + 1;  // C_P: sin, cos of x and z; 1

  explicit TranslationGridImpl(const ModelConfig& cfg);

  // Per-cell features (N, C_L, G, G) of N rasters (rows z, columns x, cells of the
  // normalised tx / tz square): 1x1 projections of the raster and of the CNN's maps at
  // three scales, sampled at the cell centres, summed, ReLU, then a 1x1 convolution.
  torch::Tensor cell_features(const OccupancyMaps& maps);
  // Mixture parameters (N, 3G) of tx from decoder states h (N, D) at the tx slot and the
  // object's cell features (N, C_L + fit, G, G), the last channel log(fit) with fit.
  torch::Tensor tx_params(const torch::Tensor& h, const torch::Tensor& cells);
  // The fit term's weight (N) for decoder states h (N, D): fit_scale, times exp(fit_gate(h))
  // with the class footprint.
  torch::Tensor fit_weight(const torch::Tensor& h);
  // Mixture parameters (N, 3G) of tz given tx (N) in [-1, 1].
  torch::Tensor tz_params(const torch::Tensor& h, const torch::Tensor& cells,
                          const torch::Tensor& tx);

  int64_t grid = 0;         // G
  bool fit = false;         // cfg.translation_fit: cells carry the fit term as channel C_L
  torch::Tensor fit_scale;  // "fit_scale" (1), with fit only: starts at 1
  // With the "class" footprint only: the fit term's weight is fit_scale exp(fit_gate(h)),
  // so each class (whose decoder state h is at the tx / tz slot) learns its own (a chair
  // may stand half under its table, a bed over nothing). D -> 1, starts at zero.
  torch::nn::Linear fit_gate{nullptr};
  // 1x1 projections to C_L of the raster and of the CNN's three maps.
  torch::nn::Conv2d proj0{nullptr}, proj1{nullptr}, proj2{nullptr}, proj3{nullptr};
  torch::nn::Conv2d mix{nullptr};                        // C_L -> C_L, 1x1, on the grid
  torch::nn::Linear query_x{nullptr}, query_z{nullptr};  // D -> 3 (C_L + C_P)
  torch::Tensor sample_points;  // buffer (1, G, G, 2): cell centres in the mask's [-1, 1]
  torch::Tensor positional;     // buffer (C_P, G, G): features of the cell centres
  torch::Tensor centres;        // buffer (G): cell centres in [-1, 1]
};
TORCH_MODULE(TranslationGrid);

}  // namespace cofs
