// Occupancy input (beyond the paper; docs/quality.md, session 13). The decoder of the
// paper sees the objects placed so far only as tokens, one number each: to keep a new
// object off them it must rebuild every footprint from (tx, tz, sx, sz, yaw) in its
// attention, and the shipped models have not learnt to (half their raw rooms collide).
// With cfg.occupancy, every decoder position of object j also gets a feature of a
// raster: the floor mask, the union of the footprints of objects 0..j-1 (the tokens the
// decoder has read before position 8 j), and the union of the footprints that the
// condition C fixes (tx, tz, sx, sz and yaw unmasked), in the floor mask's frame, through
// a small CNN whose last layer starts at zero (so --init-from starts as a no-op).
// Causal (object j-1 is complete when position 8 j is fed) and cache-compatible.
//
// The raster needs the tokenizer's affine maps inside the model: cfg.occupancy_frame
// holds the bounds of tx, tz, sx, sz, yaw and the floor-mask window (Tokenizer::
// occupancy_frame), written by the trainer, so a checkpoint alone is enough to sample.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "model/model_config.h"
#include "model/translation_grid.h"

namespace cofs {

// Soft footprints of objects in the floor mask's frame: values (..., 7) normalised as
// the tokenizer writes them -> coverage (..., m, m) in [0, 1] (row = z, column = x, as
// the floor mask). A pixel is covered in proportion to how far its centre lies inside
// each of the footprint's two axes, over one pixel (sub-pixel positions show).
torch::Tensor footprint_coverage(const torch::Tensor& val, const ModelConfig& cfg);

// cfg.occupancy_frame's map of normalised values v (any shape) of attribute attr (kTx, kTz,
// kSx, kSz or kYaw) back to metres / radians, as AttrBounds::denormalize (v clamped to
// [-1, 1]); frame_window_side: the floor mask's half-side in metres.
torch::Tensor frame_denormalize(const torch::Tensor& v, int attr, const ModelConfig& cfg);
double frame_window_side(const ModelConfig& cfg);

// The per-layout part of the raster, (B, 2, m, m): the floor mask (B, 1, m, m) and the
// union of the footprints that C fixes, of objects j < n_objects.
torch::Tensor occupancy_scene(const torch::Tensor& floor, const torch::Tensor& cond_val,
                              const torch::Tensor& cond_masked, const torch::Tensor& n_objects,
                              const ModelConfig& cfg);

// cfg.translation_fit: log(fit + 1e-3) (N, 1, G, G) for N objects with values val (N, 7)
// over free (N, 1, m, m) (1 = free floor, the floor mask's frame): fit(r, i) = the share of
// the object's footprint (its half sizes sx, sz and yaw) on free floor with its centre at
// cell (r, i) of the G x G grid over the normalised (tx, tz) square (rows z, columns x, as
// model/translation_grid.h), from 4 x 4 points spread over the footprint and bilinear
// samples of `free` (zero outside the window).
torch::Tensor footprint_fit(const torch::Tensor& free, const torch::Tensor& val, int64_t grid,
                            const ModelConfig& cfg);

// The same for footprints given in metres: half sizes hx, hz (N) and yaw (N, radians).
torch::Tensor footprint_fit_sizes(const torch::Tensor& free, const torch::Tensor& hx,
                                  const torch::Tensor& hz, const torch::Tensor& yaw, int64_t grid,
                                  const ModelConfig& cfg);

// cfg.translation_fit_footprint "class": the fit term (N, 1, G, G) of the class footprints
// (cfg.class_footprints, less half a pixel) of classes cls (N, long; one outside
// [0, n_classes), e.g. the end token, is a point) over free (N, 1, m, m): minus the area
// (in units of kFitOverlapUnit m^2, the collision metric's overlap) of the footprint centred
// at each cell that covers occupied floor or lies off the floor, at yaw 0 or turned a
// quarter, whichever covers less. Exact up to the raster (an integral image of 1 - free
// read bilinearly at the footprint's corners), so a bed drawn after a nightstand sees the
// 0.2 m^2 it would cover wherever it covers it (a 4 x 4 point sample of a 2 m bed misses it).
constexpr double kFitOverlapUnit = 0.05;
torch::Tensor class_footprint_fit(const torch::Tensor& free, const torch::Tensor& cls, int64_t grid,
                                  const ModelConfig& cfg);

// Union of the footprints of objects 0..j-1 for j in [j0, j1]: seq_val (B, K', 7) with
// K' >= j1 objects -> (B, j1 - j0 + 1, m, m).
// The same union for the class footprint's fit term, of the objects on the floor only
// (cfg.class_overhead leaves ceiling objects out; classes seq_cls (B, K'')).
// Which classes stand on the floor: (C + 1) of 1 (a floor class) and 0 (a ceiling class,
// cfg.class_overhead; none listed: every class on the floor), with `none` at row C (no class:
// an index outside [0, C) is read there).
torch::Tensor floor_class_table(const ModelConfig& cfg, float none,
                                const torch::TensorOptions& opts);

torch::Tensor prefix_floor_occupancy(const torch::Tensor& seq_cls, const torch::Tensor& seq_val,
                                     int64_t j0, int64_t j1, const ModelConfig& cfg);

torch::Tensor prefix_occupancy(const torch::Tensor& seq_val, int64_t j0, int64_t j1,
                               const ModelConfig& cfg);

// The CNN: (N, 3, m, m) -> (N, D). Four 3x3 stride-2 convolutions (16, 32, 64, 64
// channels, ReLU) down to m / 16, then a Linear to D that starts at zero. `maps` (or
// null) receives the input and the first three hidden maps (the translation grid's).
class OccupancyEncoderImpl : public torch::nn::Module {
 public:
  explicit OccupancyEncoderImpl(const ModelConfig& cfg);
  torch::Tensor forward(const torch::Tensor& x, OccupancyMaps* maps = nullptr);

  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr}, conv4{nullptr};
  torch::nn::Linear out{nullptr};  // (D, 64 (m / 16)^2), zero at creation
};
TORCH_MODULE(OccupancyEncoder);

}  // namespace cofs
