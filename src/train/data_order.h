// The order in which training visits its rooms, as one object: per epoch a permutation of
// the rooms from seed_mix(seed, 0xe90c, epoch); within chunks of 16 batches the rooms are
// sorted by object count (a batch pays for its longest room: similar lengths share a
// batch), and the epoch's batches are then shuffled. The global batch of a step depends on
// (seed, batch size, step) alone, not on how many processes train, so a run resumes with
// another number of processes and sees the same data.
#pragma once

#include <cstdint>
#include <vector>

namespace cofs {

class EpochOrder {
 public:
  // object_counts[i]: the number of objects of training room i (> 0 rooms).
  EpochOrder(std::vector<int> object_counts, int64_t batch_size, uint64_t seed);

  int64_t rooms() const { return static_cast<int64_t>(counts_.size()); }
  int64_t batch_size() const { return batch_size_; }
  int64_t steps_per_epoch() const { return steps_per_epoch_; }
  // The rooms of the global batch at `step` (epoch step / steps_per_epoch), in sample
  // order: sample i of the batch is the room at index i (its random draws come from
  // seed_mix(seed, step, i) in the trainer).
  std::vector<int64_t> batch(int64_t step);

 private:
  void build(int64_t epoch);

  std::vector<int> counts_;
  int64_t batch_size_;
  uint64_t seed_;
  int64_t steps_per_epoch_;
  int64_t epoch_ = -1;
  std::vector<int64_t> perm_;                              // rooms of the epoch, batch after batch
  std::vector<std::pair<int64_t, int64_t>> batch_ranges_;  // [lo, hi) into perm_ per batch
};

}  // namespace cofs
