// Data parallelism inside one process (issue 9): the rows of a training batch split over
// worker threads, each running the transformer's forward and backward on its share with
// one intra-op thread. On two cores this is what keeps both busy: the GEMMs of a training
// step are OpenBLAS calls with one BLAS thread, so a single step with two torch threads
// parallelises only the element-wise ops and the convolutions.
//
// - Worker 0 is the calling thread and uses the master model; worker w > 0 runs on its own
//   std::thread with a replica whose parameters and buffers share the master's storage
//   (the optimizer's in-place updates reach every replica) and whose gradients are its own.
// - The floor plan's ResNet runs once on the whole batch, on the calling thread with every
//   intra-op thread (BatchNorm statistics as with one worker); each worker gets its rows of
//   the feature as a leaf, and their gradients flow back through the ResNet in one backward.
// - Dropout: with one worker, torch's default generator (a plain training step); with more,
//   worker w draws from a generator seeded seed_mix(dropout_seed, w)
//   (model/layers.h DropoutGeneratorScope), and the replicas' gradients are added to the
//   master's in worker order, so a step is deterministic for a given worker count. Runs with
//   different worker counts differ by their dropout masks (with dropout 0, by float
//   rounding only).
//
// CPU only: a GPU runs a batch as one kernel launch stream, and the replicas would need a
// stream each.
#pragma once

#include <vector>

#include "model/cofs_model.h"

namespace cofs {

class ParallelGradient {
 public:
  // master: the model whose parameters every worker uses and whose .grad receives the sum.
  // workers >= 1 (1: everything on the calling thread, no replica).
  ParallelGradient(CofsModel master, int workers);
  ~ParallelGradient();
  ParallelGradient(const ParallelGradient&) = delete;
  ParallelGradient& operator=(const ParallelGradient&) = delete;

  int workers() const { return static_cast<int>(replicas_.size()) + 1; }

  // Teacher-forced forward and backward of the sum of the valid token NLLs of `in` (what
  // master->token_nll(master->forward(in), in).sum() computes), its rows split over the
  // workers in contiguous shares (shard_range, at most one worker per row). Adds that sum's
  // gradient to master's .grad. boundary (B, D): the floor feature of in's rows, from
  // master's graph (a distributed rank's rows of the global batch's feature); undefined:
  // master->boundary_feature(in.floor) here. Returns each worker's TokenNll (their sums and
  // counts add up to the batch's). A worker's exception is rethrown after all have stopped.
  std::vector<TokenNll> backward_sum(const ModelInput& in, const torch::Tensor& boundary,
                                     uint64_t dropout_seed);

 private:
  CofsModel master_;
  std::vector<CofsModel> replicas_;  // worker w > 0 uses replicas_[w - 1]
};

// Multiplies every defined gradient of `model` by `factor` (a sum's gradient into a mean's).
void scale_gradients(torch::nn::Module& model, double factor);

}  // namespace cofs
