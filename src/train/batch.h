// Collation of tokenised rooms into a ModelInput batch, with the COFS masking of the
// condition: C is a copy of S in which each token is replaced by MASK with a ratio
// drawn per sequence from U(mask_min, mask_max) (a fixed ratio such as 15% leaves the
// model unable to sample, see the supplement's ablation).
#pragma once

#include "core/seed.h"  // seed_mix

#include <random>
#include <vector>

#include "model/cofs_model.h"
#include "model/tokenizer.h"

namespace cofs {

struct MaskingOptions {
  double min_ratio = 0.0;
  double max_ratio = 1.0;
  // Share of sequences masked the way the token sampler's condition looks instead (beyond
  // the paper): every token before a cut drawn uniformly from [0, 8 n] visible, every one
  // from it on masked. 0 = the paper's masking for all (and the same random draws).
  double prefix_share = 0.0;
};

// rooms -> tensors on `device`; K = the largest room. rng draws the masking.
ModelInput make_batch(const std::vector<const RoomTokens*>& rooms, const ModelConfig& cfg,
                      const MaskingOptions& masking, std::mt19937_64& rng,
                      const torch::Device& device);

// Rows [a, b) of a batch, cut to the longest room among them (the rows' results do not
// depend on the padding), floor included (the occupancy input reads it). Callers that
// split a batch encode the floor plans of all its rows once (CofsModelImpl::
// boundary_feature, BatchNorm over the whole batch) and narrow the feature.
ModelInput batch_rows(const ModelInput& in, int64_t a, int64_t b);

// Uniform dequantisation noise (a deviation from the paper, see train_config.h): every
// position and size value of `room` moves by U(-bins, bins) bin widths of the 256-bin
// mixture (bin width 2/255), the yaw by U(-angle_bins, angle_bins); clipped to [-1, 1].
// The same noisy room feeds C and S.
void dequantize(RoomTokens& room, double bins, double angle_bins, std::mt19937_64& rng);

// Rooms tokenised the way training sees them: a random object order per room and a
// rotation drawn by `augment_rotation` ("any", "quarter", "none"), both from
// seed_mix(seed, 0x5c0e, room index), so every validation scores the same sequences.
std::vector<RoomTokens> encode_for_scoring(const Tokenizer& tok, const std::vector<Layout>& rooms,
                                           const std::string& augment_rotation, uint64_t seed);
// The object order of one training sequence: a random permutation (the paper); with
// probability size_order_share (0 = never, and then no extra number is drawn, so the
// stream of a run without it is unchanged) the objects sorted by floor footprint
// (half_size x * z), largest first, ties in the random order.
std::vector<int> draw_object_order(const Layout& room, double size_order_share,
                                   std::mt19937_64& rng);
// A rotation in radians for the augmentation mode (any: U(0, 2 pi); quarter: k pi / 2).
double draw_rotation(const std::string& augment_rotation, std::mt19937_64& rng);

// Sums and counts of the per-token NLL, in total and by attribute group.
struct NllBreakdown {
  enum Group { kClass = 0, kTranslation = 1, kSize = 2, kAngle = 3 };
  double sum[4] = {0, 0, 0, 0};
  double count[4] = {0, 0, 0, 0};
  double total_sum() const { return sum[0] + sum[1] + sum[2] + sum[3]; }
  double total_count() const { return count[0] + count[1] + count[2] + count[3]; }
  double per_token() const;                  // total NLL / total count (0 when empty)
  double mean(int group) const;              // per token of one group (0 when empty)
  void add(const TokenNll& nll);             // accumulates one batch (valid tokens only)
  static const char* group_name(int group);  // "class", "translation", "size", "angle"
};

// Teacher-forced NLL of `rooms` (the trainer's validation pass, also the test NLL of
// `cofs evaluate`): batches of `batch_size`, masking drawn from seed_mix(seed, 0xfa1,
// batch index), eval mode, no gradients. With shards > 1 only the batches whose index is
// shard modulo shards (one process's share of a distributed validation; the shares' sums
// add up to the whole).
NllBreakdown teacher_forced_nll(CofsModel& model, const std::vector<RoomTokens>& rooms,
                                const MaskingOptions& masking, uint64_t seed, size_t batch_size,
                                const torch::Device& device, int shard = 0, int shards = 1);

}  // namespace cofs
