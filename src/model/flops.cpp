#include "model/flops.h"

#include <atomic>

namespace cofs {

namespace {

std::atomic<uint64_t>& counter() {
  static std::atomic<uint64_t> n{0};
  return n;
}

}  // namespace

void count_flops(double flops) {
  if (flops > 0) counter().fetch_add(static_cast<uint64_t>(flops), std::memory_order_relaxed);
}

double flops_counted() {
  return static_cast<double>(counter().load(std::memory_order_relaxed));
}

}  // namespace cofs
