#include "train/data_order.h"

#include <algorithm>
#include <numeric>
#include <random>

#include "core/error.h"
#include "train/batch.h"

namespace cofs {

EpochOrder::EpochOrder(std::vector<int> object_counts, int64_t batch_size, uint64_t seed)
    : counts_(std::move(object_counts)), batch_size_(batch_size), seed_(seed) {
  if (counts_.empty()) throw InputError("EpochOrder: no rooms");
  if (batch_size_ < 1) throw InputError("EpochOrder: batch size " + std::to_string(batch_size_));
  batch_size_ = std::min<int64_t>(batch_size_, rooms());
  steps_per_epoch_ = (rooms() + batch_size_ - 1) / batch_size_;
}

void EpochOrder::build(int64_t epoch) {
  const int64_t n = rooms(), bsz = batch_size_;
  std::vector<int64_t> perm(static_cast<size_t>(n));
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937_64 prng(seed_mix(seed_, 0xe90c, static_cast<uint64_t>(epoch)));
  std::shuffle(perm.begin(), perm.end(), prng);
  const int64_t chunk = 16 * bsz;
  for (int64_t c0 = 0; c0 < n; c0 += chunk) {
    auto first = perm.begin() + c0, last = perm.begin() + std::min(n, c0 + chunk);
    std::stable_sort(first, last, [&](int64_t a, int64_t b) {
      return counts_[static_cast<size_t>(a)] < counts_[static_cast<size_t>(b)];
    });
  }
  std::vector<int64_t> order(static_cast<size_t>(steps_per_epoch_));
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), prng);
  perm_.clear();
  perm_.reserve(perm.size());
  batch_ranges_.clear();
  for (int64_t bi : order) {
    const int64_t start = static_cast<int64_t>(perm_.size());
    for (int64_t i = bi * bsz; i < std::min(n, (bi + 1) * bsz); ++i)
      perm_.push_back(perm[static_cast<size_t>(i)]);
    batch_ranges_.emplace_back(start, static_cast<int64_t>(perm_.size()));
  }
  epoch_ = epoch;
}

std::vector<int64_t> EpochOrder::batch(int64_t step) {
  const int64_t epoch = step / steps_per_epoch_;
  if (epoch != epoch_) build(epoch);
  const auto [lo, hi] = batch_ranges_[static_cast<size_t>(step % steps_per_epoch_)];
  return {perm_.begin() + lo, perm_.begin() + hi};
}

}  // namespace cofs
