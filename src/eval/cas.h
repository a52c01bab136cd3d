// Classification accuracy score (CAS / "scene classification accuracy"): how well a
// classifier tells real renders from generated ones; 50% means indistinguishable.
//
// ATISS protocol (scripts/synthetic_vs_real_classifier.py): AlexNet (torchvision
// architecture; ImageNet weights) `features` + `avgpool` (6x6) -> Linear(9216, 1) ->
// sigmoid, the whole network trained with BCE, Adam lr 1e-4, batch 256, 10 epochs;
// images are RGB / 255 (no ImageNet normalisation) at 256x256. Real train = the first N
// train+val renders, real test = test renders; the generated renders (sorted) are split
// in half, first half for training, second for testing; each split balanced to
// N = min(#real, #generated). Test accuracy after the last epoch, 10 repeats, mean +- std.
// Differences here: each repeat starts from a fresh network (ATISS's script keeps
// training the same one across its 10 repeats), and the input size, epochs and
// repeats are options (the defaults are ATISS's) because this runs on a CPU.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "render/render.h"

namespace cofs {

struct CasOptions {
  int epochs = 10;          // ATISS: 10
  int repeats = 10;         // ATISS: 10
  int batch_size = 256;     // ATISS: 256
  double lr = 1e-4;         // ATISS: Adam 1e-4
  int image_size = 256;     // input side, pixels; ATISS: 256 (the render size)
  std::filesystem::path alexnet_weights;  // TorchScript or state dict of torchvision's alexnet
  uint64_t seed = 1;
  bool quiet = false;       // no progress bar
  void validate() const;
};

struct CasResult {
  std::vector<double> accuracies;  // test accuracy per repeat, in [0, 1]
  MeanStd accuracy;
  bool pretrained = false;         // ImageNet weights loaded
  std::string weights;             // what was loaded, or "none: trained from scratch"
  int64_t train_per_class = 0;     // N of the training split (real = generated = N)
  int64_t test_per_class = 0;
  int64_t steps_per_repeat = 0;    // optimiser steps of one repeat (epochs x batches)
  // Mean training BCE of the last epoch, averaged over repeats: near ln 2 = 0.693 the
  // classifier learned nothing and a CAS near 50% says nothing about the layouts.
  double last_epoch_loss = 0;
  double seconds = 0;
};

// Trains and tests the classifier `opts.repeats` times. Needs at least 2 generated and
// 1 real image of each split; throws InputError otherwise, and for weights that cannot
// be read or do not fit AlexNet.
CasResult classification_accuracy(const std::vector<Image>& real_train, const std::vector<Image>& real_test,
                                  const std::vector<Image>& generated, const CasOptions& opts);

// The number of real training renders the protocol uses for `n_generated` generated
// ones (so that the caller renders only those): min(n_real_train, n_generated / 2).
int64_t cas_real_train_needed(int64_t n_real_train, int64_t n_generated);

}  // namespace cofs
