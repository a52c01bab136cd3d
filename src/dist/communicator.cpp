#include "dist/communicator.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <map>

#include "core/error.h"

#ifdef COFS_WITH_GLOO
#include <torch/csrc/distributed/c10d/FileStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#endif

namespace cofs {

void DistOptions::validate() const {
  if (store != "tcp" && (store.rfind("file:", 0) != 0 || store.size() <= 5)) {
    throw InputError("--dist-store must be tcp or file:PATH, got '" + store + "'");
  }
  if (!std::isfinite(timeout_s) || timeout_s <= 0) {
    throw InputError("--dist-timeout must be > 0 seconds, got " + std::to_string(timeout_s));
  }
}

std::pair<int64_t, int64_t> shard_range(int64_t n, int rank, int world) {
  TORCH_CHECK(world >= 1 && rank >= 0 && rank < world, "shard_range: rank ", rank, " of ", world);
  const int64_t base = n / world, extra = n % world;
  const int64_t begin = rank * base + std::min<int64_t>(rank, extra);
  return {begin, begin + base + (rank < extra ? 1 : 0)};
}

#ifdef COFS_WITH_GLOO
struct Communicator::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
};
#else
struct Communicator::Impl {};
#endif

Communicator::Communicator() = default;
Communicator::~Communicator() = default;

namespace {

std::string first_line(const std::string& s) {
  const size_t nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

}  // namespace

Communicator::Communicator(const LaunchEnv& env, const DistOptions& opts)
    : rank_(env.rank), world_size_(env.world_size), timeout_s_(opts.timeout_s) {
  opts.validate();
  if (!env.distributed()) return;
#ifndef COFS_WITH_GLOO
  throw InputError(
      "this cofs was built without c10d Gloo (LibTorch's distributed headers were not found): "
      "it cannot join a run of " +
      std::to_string(env.world_size) + " processes");
#else
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(opts.timeout_s * 1000));
  impl_ = std::make_unique<Impl>();
  try {
    if (opts.store == "tcp") {
      c10d::TCPStoreOptions so;
      so.port = static_cast<std::uint16_t>(env.master_port);
      so.isServer = env.rank == 0;
      so.numWorkers = static_cast<size_t>(env.world_size);
      so.waitWorkers = true;
      so.timeout = timeout;
      impl_->store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
    } else {
      impl_->store = c10::make_intrusive<c10d::FileStore>(opts.store.substr(5), env.world_size);
      impl_->store->setTimeout(timeout);
    }
    auto go = c10d::ProcessGroupGloo::Options::create(timeout);
    if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME")) {
      go->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    } else if (env.master_addr == "127.0.0.1" || env.master_addr == "localhost") {
      go->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    } else {
      go->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    }
    go->threads = 2;
    impl_->group =
        c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, env.rank, env.world_size, go);
  } catch (const std::exception& e) {
    throw DistError(env.describe() + ": rendezvous failed within " +
                    std::to_string(opts.timeout_s) + " s (are all " +
                    std::to_string(env.world_size) + " processes started, is " + env.master_addr +
                    ":" + std::to_string(env.master_port) +
                    " reachable?): " + first_line(e.what()));
  }
  spdlog::info("distributed: {} joined", env.describe());
#endif
}

#ifdef COFS_WITH_GLOO
namespace {

void wait_for(const c10::intrusive_ptr<c10d::Work>& work, const char* what, int rank, int world,
              double timeout_s) {
  try {
    work->wait(std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000)));
  } catch (const std::exception& e) {
    throw DistError(std::string(what) + " failed on rank " + std::to_string(rank) + " of " +
                    std::to_string(world) + " (a process stopped, or did not answer within " +
                    std::to_string(timeout_s) + " s): " + first_line(e.what()));
  }
}

// `tensors` (one dtype) flattened into one CPU tensor, `collective` started on it and
// waited for (DistError on failure, naming `what`), the result copied back into place.
template <typename Collective>
void on_flat(const std::vector<at::Tensor>& tensors, const char* what, int rank, int world,
             double timeout_s, Collective collective) {
  std::vector<at::Tensor> parts;
  for (const auto& t : tensors) parts.push_back(t.detach().to(torch::kCPU).reshape({-1}));
  std::vector<at::Tensor> flat{torch::cat(parts)};
  try {
    wait_for(collective(flat), what, rank, world, timeout_s);
  } catch (const DistError&) {
    throw;
  } catch (const std::exception& e) {
    throw DistError(std::string(what) + " failed on rank " + std::to_string(rank) + ": " +
                    first_line(e.what()));
  }
  int64_t off = 0;
  for (const auto& t : tensors) {
    const int64_t n = t.numel();
    t.detach().copy_(flat[0].narrow(0, off, n).view(t.sizes()));
    off += n;
  }
}

}  // namespace
#endif

void Communicator::broadcast(const std::vector<at::Tensor>& tensors, int root) {
  if (!distributed() || tensors.empty()) return;
#ifdef COFS_WITH_GLOO
  torch::NoGradGuard ng;
  // One collective per dtype: flattened copies, then back into place.
  std::map<c10::ScalarType, std::vector<at::Tensor>> by_type;
  for (const auto& t : tensors) by_type[t.scalar_type()].push_back(t);
  for (auto& [type, group] : by_type) {
    c10d::BroadcastOptions o;
    o.rootRank = root;
    on_flat(group, "broadcast", rank_, world_size_, timeout_s_,
            [&](std::vector<at::Tensor>& flat) { return impl_->group->broadcast(flat, o); });
  }
#endif
}

void Communicator::all_reduce_sum(const std::vector<at::Tensor>& tensors, int64_t bucket_bytes) {
  if (!distributed() || tensors.empty()) return;
#ifdef COFS_WITH_GLOO
  torch::NoGradGuard ng;
  size_t i = 0;
  while (i < tensors.size()) {
    // A bucket: consecutive tensors of one dtype up to bucket_bytes (at least one).
    const auto type = tensors[i].scalar_type();
    std::vector<at::Tensor> bucket;
    int64_t bytes = 0;
    while (i < tensors.size() && tensors[i].scalar_type() == type &&
           (bucket.empty() || bytes + tensors[i].nbytes() <= static_cast<size_t>(bucket_bytes))) {
      bytes += static_cast<int64_t>(tensors[i].nbytes());
      bucket.push_back(tensors[i++]);
    }
    c10d::AllreduceOptions o;
    o.reduceOp = c10d::ReduceOp::SUM;
    on_flat(bucket, "all-reduce", rank_, world_size_, timeout_s_,
            [&](std::vector<at::Tensor>& flat) { return impl_->group->allreduce(flat, o); });
  }
#endif
}

void Communicator::all_reduce_sum(double* values, size_t n) {
  if (!distributed() || n == 0) return;
  auto t = torch::from_blob(values, {static_cast<int64_t>(n)}, torch::kDouble).clone();
  all_reduce_sum(std::vector<at::Tensor>{t});
  std::memcpy(values, t.data_ptr<double>(), n * sizeof(double));
}

bool Communicator::any(bool flag) {
  if (!distributed()) return flag;
  double v = flag ? 1.0 : 0.0;
  all_reduce_sum(&v, 1);
  return v > 0.5;
}

void Communicator::barrier() {
  if (!distributed()) return;
#ifdef COFS_WITH_GLOO
  try {
    wait_for(impl_->group->barrier(), "barrier", rank_, world_size_, timeout_s_);
  } catch (const DistError&) {
    throw;
  } catch (const std::exception& e) {
    throw DistError("barrier failed on rank " + std::to_string(rank_) + ": " +
                    first_line(e.what()));
  }
#endif
}

}  // namespace cofs
