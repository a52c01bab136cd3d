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
// training the same one across its 10 repeats), and every setting is an option; the
// defaults (cas_atiss_options, `cofs evaluate --cas-preset atiss`) are ATISS's.
//
// Sanity check (not ATISS; `cofs evaluate` runs it before CAS): the same classifier on
// ground truth vs the same rooms with shuffled object positions (cas_shuffle_positions).
// CAS is only meaningful when the classifier can learn that (>= kCasSanityThreshold).
//
// CPU settings (cas_cpu_options, `--cas-preset cpu`; deviations from ATISS, for runs
// without ImageNet weights on one CPU thread): a small CNN (CasNetKind::kSmall) instead
// of AlexNet, 64 px instead of 256, 30 epochs instead of 10, batch 16 instead of 256,
// Adam lr 1e-3 instead of 1e-4, random flips / quarter turns of the training images
// (ATISS: none), 3 repeats instead of 10. Chosen by measurement: sanity accuracy (ground
// truth vs shuffled positions) on the first 200 test bedrooms of the synthetic dataset
// (`cofs synth --room-type bedroom --rooms 5000 --seed 1`; 100 + 100 renders to train,
// 100 + 100 to test), 3 repeats each, one torch thread on a 2-core machine shared with
// two training runs (times: all 3 repeats, the two slowest with an older, slower flip):
//   alexnet 64 px, 3 epochs, batch 64, lr 1e-4 (the old CPU run)    0.512 (BCE 0.692)
//   alexnet 64 px, 10 epochs, batch 256, lr 1e-4 (ATISS but size)   0.553 (BCE 0.675)
//   alexnet 64 px, 30 epochs, batch 16, lr 1e-4                     0.798 (BCE 0.000: overfits)
//   alexnet 64 px, 30 epochs, batch 16, lr 1e-4, flips              0.883 +- 0.057
//   alexnet 64 px, 30 epochs, batch 16, lr 1e-3, flips              0.712 +- 0.180 (unstable)
//   alexnet 128 px, 20 epochs, batch 16, lr 1e-4, flips             0.925 +- 0.029, 187 s
//   small 64 px, 30 epochs, batch 16, lr 1e-4, flips                0.878 +- 0.015
//   small 64 px, 30 epochs, batch 16, lr 1e-3                       0.900 +- 0.027
//   small 64 px, 30 epochs, batch 16, lr 1e-3, flips (chosen)       0.953 +- 0.028, 104 s
//   small 64 px, 15 epochs, batch 16, lr 1e-3, flips                0.913 +- 0.054, 63 s
//   small 64 px, 20 epochs, batch 32, lr 1e-3, flips                0.912 +- 0.022, 69 s
//   small 48 px, 30 epochs, batch 16, lr 1e-3, flips                0.878 +- 0.098
//   chosen, 100 rooms (50 + 50 to train)                            0.840 +- 0.083
// Through `cofs --threads 1 evaluate --model models/bedroom.pt --data data/bedroom
// --max-rooms 200 --cas-preset cpu` (shuffle seed of evaluate): sanity 0.978 +- 0.010 in
// 28 s, CAS of the shipped bedroom model 0.80 +- 0.11 in 26 s; the old CPU run's
// settings (--cas-size 64 --cas-epochs 3 --cas-batch 64): sanity 0.512, flagged.
// Optimiser steps matter most (ATISS's batch 256 is one step per epoch on 200 images:
// 10 steps in all; 30 epochs of batch 16 are 390), then flips (without them the
// classifier learns the 100 training images per class by heart, train BCE -> 0). With
// `--alexnet` ImageNet weights use `--cas-preset atiss` (optionally with --cas-size,
// --cas-epochs, --cas-batch for CPU time).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "layout/layout.h"
#include "render/render.h"

namespace cofs {

// Classifier architectures.
enum class CasNetKind {
  kAlexNet,  // ATISS: torchvision's AlexNet features + avgpool(6x6) + Linear(9216, 1)
  kSmall,    // not ATISS, for CPU runs: 4 conv3x3 + BatchNorm + ReLU blocks (16-32-64-64
             // channels, max-pool 2 after the first three), global max-pool, Linear(64, 1)
};
const char* cas_net_name(CasNetKind k);          // "alexnet", "small"
CasNetKind parse_cas_net(const std::string& s);  // InputError for anything else

struct CasOptions {
  int epochs = 10;                        // ATISS: 10
  int repeats = 10;                       // ATISS: 10
  int batch_size = 256;                   // ATISS: 256
  double lr = 1e-4;                       // ATISS: Adam 1e-4
  int image_size = 256;                   // input side, pixels; ATISS: 256 (the render size)
  CasNetKind net = CasNetKind::kAlexNet;  // ATISS: AlexNet
  // Not ATISS: each training image is flipped / rotated by a random one of the 8
  // symmetries of the square every time it is drawn (top-down renders: a mirrored room
  // is as real as the original).
  bool augment = false;
  std::filesystem::path alexnet_weights;  // TorchScript or state dict of torchvision's alexnet
  uint64_t seed = 1;
  bool quiet = false;  // no progress bar
  void validate() const;
  // A one-line summary ("alexnet 256 px, 10 epochs, ...").
  std::string describe() const;
  // All settings are ATISS's (ImageNet weights given, AlexNet, 256 px, 10 epochs, 10
  // repeats, batch 256, lr 1e-4, no augmentation).
  bool is_atiss() const;
};

// ATISS's protocol (the defaults; ImageNet weights still have to be given).
CasOptions cas_atiss_options();
// The settings chosen by measurement for CPU runs without ImageNet weights (see the
// comment at the top): small net, 64 px, 30 epochs, batch 16, lr 1e-3, flips, 3 repeats.
CasOptions cas_cpu_options();
// "atiss" or "cpu"; InputError for anything else.
CasOptions cas_preset(const std::string& name);

struct CasResult {
  std::vector<double> accuracies;  // test accuracy per repeat, in [0, 1]
  MeanStd accuracy;
  bool pretrained = false;      // ImageNet weights loaded
  std::string weights;          // what was loaded, or "none: trained from scratch"
  int64_t train_per_class = 0;  // N of the training split (real = generated = N)
  int64_t test_per_class = 0;
  int64_t steps_per_repeat = 0;  // optimiser steps of one repeat (epochs x batches)
  // Mean training BCE of the last epoch, averaged over repeats: near ln 2 = 0.693 the
  // classifier learned nothing and a CAS near 50% says nothing about the layouts.
  double last_epoch_loss = 0;
  double seconds = 0;
};

// Trains and tests the classifier `opts.repeats` times. Needs at least 2 generated and
// 1 real image of each split; throws InputError otherwise, and for weights that cannot
// be read or do not fit AlexNet.
CasResult classification_accuracy(const std::vector<Image>& real_train,
                                  const std::vector<Image>& real_test,
                                  const std::vector<Image>& generated, const CasOptions& opts);

// The sanity check run before CAS is reported (not ATISS): the same classifier, options
// and split sizes, with the generated renders replaced by renders of the ground-truth
// rooms with their objects' positions shuffled (cas_shuffle_positions). A classifier
// that cannot tell those apart well above chance (accuracy < kCasSanityThreshold)
// cannot judge generated layouts either, and its CAS is flagged as not meaningful.
constexpr double kCasSanityThreshold = 0.75;

// Each room with the floor-plan positions (x, z) of its objects permuted by a random
// cyclic permutation (Sattolo: no object keeps its place); heights, sizes, yaws and
// classes stay. An object alone in its room moves to a uniform point of the floor's
// bounding box. Deterministic in `seed`.
std::vector<Layout> cas_shuffle_positions(const std::vector<Layout>& rooms, uint64_t seed);

// The number of real training renders the protocol uses for `n_generated` generated
// ones (so that the caller renders only those): min(n_real_train, n_generated / 2).
int64_t cas_real_train_needed(int64_t n_real_train, int64_t n_generated);

}  // namespace cofs
