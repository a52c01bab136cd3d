// Collation of tokenised rooms into a ModelInput batch, with the COFS masking of the
// condition: C is a copy of S in which each token is replaced by MASK with a ratio
// drawn per sequence from U(mask_min, mask_max) (a fixed ratio such as 15% leaves the
// model unable to sample, see the supplement's ablation).
#pragma once

#include <random>
#include <vector>

#include "model/cofs_model.h"
#include "model/tokenizer.h"

namespace cofs {

struct MaskingOptions {
  double min_ratio = 0.0;
  double max_ratio = 1.0;
};

// rooms -> tensors on `device`; K = the largest room. rng draws the masking.
ModelInput make_batch(const std::vector<const RoomTokens*>& rooms, const ModelConfig& cfg,
                      const MaskingOptions& masking, std::mt19937_64& rng,
                      const torch::Device& device);

// Teacher-forced NLL of `rooms` (the trainer's validation pass, also the test NLL of
// `cofs evaluate`): batches of `batch_size`, masking drawn from seed_mix(seed, 0xfa1,
// batch index), eval mode, no gradients. Returns {sum over tokens, token count}.
std::pair<double, double> teacher_forced_nll(CofsModel& model, const std::vector<RoomTokens>& rooms,
                                             const MaskingOptions& masking, uint64_t seed,
                                             size_t batch_size, const torch::Device& device);

// 64-bit mix of several integers (splitmix64), for per-step / per-sample seeds.
uint64_t seed_mix(uint64_t a, uint64_t b, uint64_t c = 0);

}  // namespace cofs
