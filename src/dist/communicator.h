// Collective communication between the processes of one training run, on LibTorch's own
// distributed layer (c10d): rendezvous through a c10d TCPStore (rank 0 serves it at
// MASTER_ADDR:MASTER_PORT) or a FileStore on a shared disk, and a ProcessGroupGloo for
// the collectives (CPU tensors; the trainer moves gradients to the CPU when it trains on
// another device). A single-process Communicator does nothing and costs nothing, so the
// trainer calls the same functions in both cases.
//
// Every collective waits at most `timeout_s`; a peer that died or hung makes it throw a
// DistError naming the operation, this rank and the timeout, so that no rank waits
// forever. Built without c10d Gloo (COFS_WITH_GLOO undefined: a LibTorch without its
// headers), the single-process Communicator still works and a multi-process one throws.
//
// The header keeps torch out (at::Tensor is only declared) so that callers which do not
// communicate compile fast.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "dist/launch_env.h"

namespace at {
class Tensor;
}

namespace cofs {

// A collective failed: a peer died, the network failed, or the timeout passed.
class DistError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DistOptions {
  // "tcp" (c10d TCPStore at the launch environment's master address) or "file:PATH" (a
  // c10d FileStore at PATH, on a disk every process sees; delete it between runs).
  std::string store = "tcp";
  double timeout_s = 300;  // per collective and for the rendezvous
  void validate() const;
};

class Communicator {
 public:
  // A single process: rank 0 of 1, every collective a no-op.
  Communicator();
  // Joins the run described by `env` (env.world_size > 1): blocks until every rank has
  // arrived or the timeout passes (DistError).
  Communicator(const LaunchEnv& env, const DistOptions& opts);
  ~Communicator();
  Communicator(const Communicator&) = delete;
  Communicator& operator=(const Communicator&) = delete;

  int rank() const { return rank_; }
  int world_size() const { return world_size_; }
  bool distributed() const { return world_size_ > 1; }
  bool is_main() const { return rank_ == 0; }

  // Copies rank `root`'s tensors into every rank's (same shapes and dtypes everywhere).
  void broadcast(const std::vector<at::Tensor>& tensors, int root = 0);
  // Sums the tensors over the ranks in place, flattened into buckets of at most
  // bucket_bytes (one collective per bucket and dtype).
  void all_reduce_sum(const std::vector<at::Tensor>& tensors, int64_t bucket_bytes = 25 << 20);
  // Sums n doubles over the ranks in place.
  void all_reduce_sum(double* values, size_t n);
  // True on every rank when `flag` is true on any.
  bool any(bool flag);
  void barrier();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int rank_ = 0, world_size_ = 1;
  double timeout_s_ = 0;
};

// The rows [begin, end) of a batch of n rows that rank `rank` of `world` takes: contiguous,
// sizes differing by at most one, in rank order.
std::pair<int64_t, int64_t> shard_range(int64_t n, int rank, int world);

}  // namespace cofs
