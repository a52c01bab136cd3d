// Yaw fit (beyond the paper; docs/quality.md, session 34). The shipped models turn a wall
// object's back to its nearest wall in 85-92% of raw rooms (ground truth: 100%); most of
// the rest stand with a side to the wall. By the time the yaw is drawn (the paper's order:
// class, translation, size, angle) the object's centre and half sizes are known, so for
// any yaw the gaps between its footprint and the floor boundary along its back, front and
// sides can be read off the floor mask, exactly the quantities the orientation metric
// (back_faces_nearest_wall, layout/geometry.h) compares. With cfg.angle_fit every
// component m of the yaw mixture gets, on its logit, minus w(h) times a penalty of its
// mean yaw: (back gap - nearest other gap - 0.05 m, when positive) + (how far the nearest
// side pokes off the floor), in units of 0.1 m. w(h) = scale exp(gate(h)) per decoder
// state (h at the yaw slot carries the class: a chair can learn to ignore walls); scale
// starts at 1 and the gate at zero. Components stay logistics, so the loss, sampling and
// queries (model/mixture.h) are unchanged. Unlike the translation grid's fit term this
// needs no new raster: the floor mask (B, 1, m, m) of the model input is enough.
// cfg.angle_fit_overlap (session 35) adds, with its own weight, the area the footprint at the
// component's mean covers of the floor objects drawn before it: of the raw collisions of the
// shipped dining model, a quarter turn of the later object would undo 137 of 376 (93 of 175
// dining tables), of the living model's 195 of 467. cfg.angle_fit_walls "wall_standing"
// (session 36) keeps the wall part to beds and wall furniture: untrained, applied to every
// class, it cost the living model 0.36 nats of NLL per token (chairs and sofas turned to walls).
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "model/model_config.h"

namespace cofs {

// Largest penalty (units of 0.1 m): a component whose yaw puts the back 2 m further from the
// wall than a side is as unlikely as one 5 m further.
constexpr double kAngleFitMax = 20.0;

// Gaps (N, A, 4) in metres between the footprints of N objects (values val (N, 7), normalised
// as the tokenizer writes them; tx, tz, sx, sz are read) turned to each of A yaws (N, A,
// radians) and the boundary of floor (G, 1, m, m; the floor mask, 1 = floor, 0 beyond the
// window; G divides N and object i stands on floor i / (N / G), so a batch's K objects share
// their room's mask without a copy) along the object's back, front, right and left, in that
// order (as
// back_faces_nearest_wall): the distance from the centre to the first bilinear sample of the
// mask below 0.5 (samples every half pixel, up to the window's diagonal) less the half depth
// (back, front) or half width (right, left).
torch::Tensor wall_gaps(const torch::Tensor& floor, const torch::Tensor& val,
                        const torch::Tensor& yaw, const ModelConfig& cfg);

// The penalty (N, A) of gaps (N, A, 4), in units of 0.1 m, at most kAngleFitMax:
// relu(back - min(front, right, left) - 0.05) + relu(-min(back, front, right, left)).
torch::Tensor angle_fit_penalty(const torch::Tensor& gaps);

// cfg.angle_fit_overlap: the area (N, A) in m^2 that the footprints of N objects (values val
// (N, 7): tx, tz, sx, sz) turned to each of A yaws (N, A, radians) cover of occupied (N, 1, m,
// m; 1 = covered, the floor mask's frame): the mean of bilinear samples of `occupied` at
// kOverlapPoints x kOverlapPoints points spread over the turned footprint, times its area.
constexpr int64_t kOverlapPoints = 8;
torch::Tensor footprint_overlap(const torch::Tensor& occupied, const torch::Tensor& val,
                                const torch::Tensor& yaw, const ModelConfig& cfg);

// Its penalty (N, A): the area in units of kFitOverlapUnit (0.05 m^2, the collision metric's
// overlap), at most kAngleFitMax.
torch::Tensor overlap_penalty(const torch::Tensor& area);

// The yaw fit's floor input for objects j0..j1 of seq_cls (B, K'), seq_val (B, K', 7) on
// floor (B, 1, m, m): the floor itself without cfg.angle_fit_overlap, else (B n, 2, m, m),
// n = j1 - j0 + 1, object-major per layout: the floor mask and the union of the footprints of
// the floor objects before object j (prefix_floor_occupancy), zero where object j is itself
// a ceiling object (cfg.class_overhead) or no class (the end token): a lamp over a table
// does not collide with it.
torch::Tensor angle_fit_floor(const torch::Tensor& floor, const torch::Tensor& seq_cls,
                              const torch::Tensor& seq_val, int64_t j0, int64_t j1,
                              const ModelConfig& cfg);

class AngleFitImpl : public torch::nn::Module {
 public:
  explicit AngleFitImpl(const ModelConfig& cfg);

  // The yaw head's mixture parameters params (N, 3M') (M' = cfg.mixture_components(), the
  // first cfg.n_mixtures real) with each real component's logit less weight(h) times the
  // penalty of its mean, for decoder states h (N, D) at the yaw slot, the floor masks floor
  // (G, 1, m, m; G divides N, as wall_gaps; with cfg.angle_fit_overlap (N, 2, m, m) as
  // angle_fit_floor writes it) and the objects' values val (N, 7). The means are read, not
  // differentiated through (the term reweights components; it does not move them). With
  // cfg.angle_fit_walls "wall_standing" the wall part counts only for the objects whose class
  // cls (N; the class token, drawn before the yaw) angle_fit_wall_classes lists.
  torch::Tensor forward(const torch::Tensor& h, const torch::Tensor& params,
                        const torch::Tensor& floor, const torch::Tensor& val,
                        const torch::Tensor& cls = {});
  // scale exp(gate(h)): (N).
  torch::Tensor weight(const torch::Tensor& h);
  // cfg.angle_fit_overlap: the overlap penalty's own weight, overlap_scale
  // exp(overlap_gate(h)) (N) (a table learns a weight for chairs, not for walls).
  torch::Tensor overlap_weight(const torch::Tensor& h);

  torch::Tensor scale;              // "scale" (1): starts at 1
  torch::nn::Linear gate{nullptr};  // D -> 1, zero at creation
  torch::Tensor overlap_scale;      // "overlap_scale" (1), with angle_fit_overlap: starts at 1
  torch::nn::Linear overlap_gate{nullptr};  // D -> 1, zero at creation

 private:
  ModelConfig cfg_;
};
TORCH_MODULE(AngleFit);

}  // namespace cofs
