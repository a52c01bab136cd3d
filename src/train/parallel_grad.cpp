#include "train/parallel_grad.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>
#include <torch/torch.h>

#include <exception>
#include <thread>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "core/seed.h"
#include "dist/communicator.h"  // shard_range
#include "model/layers.h"       // DropoutGeneratorScope
#include "train/batch.h"        // batch_rows

namespace cofs {

namespace {

// The calling thread's OpenMP team size set to n for the scope (ATen's intra-op
// parallelism reads it per thread), restored after.
class OmpThreadsScope {
 public:
  explicit OmpThreadsScope(int n) {
    at::internal::lazy_init_num_threads();  // else ATen's first parallel_for resets it
#ifdef _OPENMP
    previous_ = omp_get_max_threads();
    omp_set_num_threads(n);
#else
    (void)n;
#endif
  }
  ~OmpThreadsScope() {
#ifdef _OPENMP
    omp_set_num_threads(previous_);
#endif
  }
  OmpThreadsScope(const OmpThreadsScope&) = delete;
  OmpThreadsScope& operator=(const OmpThreadsScope&) = delete;

 private:
  int previous_ = 1;
};

// A model of master's configuration whose parameters and buffers are master's storage.
// Its own initialisation draws from a generator of its own, not torch's default one.
CofsModel make_replica(const CofsModel& master) {
  auto gen = at::detail::getDefaultCPUGenerator();
  at::Tensor state;
  {
    std::lock_guard<std::mutex> lock(gen.mutex());
    state = gen.get_state();
  }
  CofsModel replica(master->config());
  {
    std::lock_guard<std::mutex> lock(gen.mutex());
    gen.set_state(state);
  }
  torch::NoGradGuard ng;
  auto src = master->named_parameters();
  for (auto& p : replica->named_parameters()) {
    const torch::Tensor* m = src.find(p.key());
    TORCH_CHECK(m != nullptr, "ParallelGradient: master has no parameter ", p.key());
    p.value().set_data(m->data());
  }
  auto srcb = master->named_buffers();
  for (auto& b : replica->named_buffers()) {
    const torch::Tensor* m = srcb.find(b.key());
    TORCH_CHECK(m != nullptr, "ParallelGradient: master has no buffer ", b.key());
    b.value().set_data(m->data());
  }
  return replica;
}

}  // namespace

ParallelGradient::ParallelGradient(CofsModel master, int workers) : master_(std::move(master)) {
  TORCH_CHECK(workers >= 1, "ParallelGradient: workers must be >= 1, got ", workers);
  if (workers > 1) {
    const auto params = master_->parameters();
    TORCH_CHECK(params.empty() || params.front().device().is_cpu(),
                "ParallelGradient: more than one worker needs the model on the CPU, it is on ",
                params.front().device().str());
  }
  for (int w = 1; w < workers; ++w) replicas_.push_back(make_replica(master_));
}

ParallelGradient::~ParallelGradient() = default;

std::vector<TokenNll> ParallelGradient::backward_sum(const ModelInput& in,
                                                     const torch::Tensor& boundary,
                                                     uint64_t dropout_seed) {
  const int64_t rows = in.n_objects.size(0);
  if (replicas_.empty()) {  // torch's default generator, as a plain training step
    TokenNll nll = master_->token_nll(
        boundary.defined() ? master_->forward(in, boundary) : master_->forward(in), in);
    nll.sum().backward();
    return {nll};
  }
  TORCH_CHECK(!boundary.defined() || boundary.size(0) == rows, "ParallelGradient: boundary has ",
              boundary.defined() ? boundary.size(0) : 0, " rows, the batch ", rows);
  const int used = static_cast<int>(std::min<int64_t>(workers(), rows));
  // (B, D), part of master's graph: the ResNet once, with every intra-op thread.
  const torch::Tensor feature = boundary.defined() ? boundary : master_->boundary_feature(in.floor);
  std::vector<ModelInput> parts(static_cast<size_t>(used));
  std::vector<torch::Tensor> leaves(static_cast<size_t>(used));  // (B_w, D) each
  for (int w = 0; w < used; ++w) {
    const auto [a, b] = shard_range(rows, w, used);
    parts[static_cast<size_t>(w)] = batch_rows(in, a, b);
    leaves[static_cast<size_t>(w)] =
        feature.detach().narrow(0, a, b - a).clone().requires_grad_(feature.requires_grad());
  }
  std::vector<TokenNll> nlls(static_cast<size_t>(used));
  std::vector<std::exception_ptr> errors(static_cast<size_t>(used));
  const bool training = master_->is_training();
  auto work = [&](int w) {
    try {
      OmpThreadsScope one(1);
      DropoutGeneratorScope scope(seed_mix(dropout_seed, static_cast<uint64_t>(w)));
      CofsModel& m = w == 0 ? master_ : replicas_[static_cast<size_t>(w - 1)];
      m->train(training);
      const ModelInput& part = parts[static_cast<size_t>(w)];
      TokenNll nll = m->token_nll(m->forward(part, leaves[static_cast<size_t>(w)]), part);
      nll.sum().backward();
      nlls[static_cast<size_t>(w)] = std::move(nll);
    } catch (...) {
      errors[static_cast<size_t>(w)] = std::current_exception();
    }
  };
  std::vector<std::thread> threads;
  for (int w = 1; w < used; ++w) threads.emplace_back(work, w);
  work(0);
  for (auto& t : threads) t.join();
  for (auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  // Through the ResNet (master's parameters), then the replicas' gradients in worker order.
  if (feature.requires_grad()) {
    std::vector<torch::Tensor> grads;
    for (const auto& leaf : leaves) grads.push_back(leaf.grad());
    feature.backward(torch::cat(grads, 0));
  }
  torch::NoGradGuard ng;
  auto mine = master_->parameters();
  for (int w = 1; w < used; ++w) {
    auto theirs = replicas_[static_cast<size_t>(w - 1)]->parameters();
    for (size_t i = 0; i < mine.size(); ++i) {
      torch::Tensor& g = theirs[i].mutable_grad();
      if (!g.defined()) continue;
      if (mine[i].grad().defined()) {
        mine[i].mutable_grad().add_(g);
      } else {
        mine[i].mutable_grad() = g.clone();
      }
      g = torch::Tensor();
    }
  }
  return nlls;
}

void scale_gradients(torch::nn::Module& model, double factor) {
  torch::NoGradGuard ng;
  for (auto& p : model.parameters()) {
    if (p.grad().defined()) p.mutable_grad().mul_(factor);
  }
}

}  // namespace cofs
