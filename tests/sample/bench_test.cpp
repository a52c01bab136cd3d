// cofs bench's achieved GFLOP/s: the kernels' FLOP count (model/flops.h) is what they
// compute (2 m in out for a linear layer, 4 B H Tq Tk dh for attention), and a sampling
// row of run_bench reports a rate whose work per layout does not depend on the batch.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "core/error.h"
#include "model/flops.h"
#include "model/layers.h"
#include "model/packed_linear.h"
#include "sample/bench.h"

namespace cofs {
namespace {

TEST(Flops, LinearRowsCountsTwoMultiplyAddsPerWeightAndRow) {
  torch::manual_seed(3);
  auto w = torch::randn({40, 24}), b = torch::randn({40}), x = torch::randn({2, 5, 24});
  PackedLinearCache cache;
  double before = flops_counted();
  linear_rows(x, w, b, cache);  // packed kernel
  EXPECT_DOUBLE_EQ(flops_counted() - before, 2.0 * 10 * 24 * 40);
  before = flops_counted();
  linear_rows(x, w.t().contiguous().t(), b, cache);  // not packable: the BLAS fallback
  EXPECT_DOUBLE_EQ(flops_counted() - before, 2.0 * 10 * 24 * 40);
}

TEST(Flops, SelfAttentionCountsProjectionsAndBothProducts) {
  torch::manual_seed(4);
  MultiheadAttention attn(32, 4, 0.0);
  attn->eval();
  torch::NoGradGuard no_grad;
  auto x = torch::randn({2, 7, 32});  // (B, T, D)
  const double before = flops_counted();
  attn->self_attend_eval(x, torch::Tensor());
  const double proj = 2.0 * 14 * 32 * 96 + 2.0 * 14 * 32 * 32;  // QKV and output, 14 rows
  const double core = 4.0 * 2 * 4 * 7 * 7 * 8;                  // scores and weighted sum
  EXPECT_DOUBLE_EQ(flops_counted() - before, proj + core);
}

TEST(Bench, SamplingRowsReportARateWhoseWorkPerLayoutIsTheSameAtEveryBatch) {
  BenchOptions o;
  o.network_config =
      (std::filesystem::path(COFS_SOURCE_DIR) / "configs" / "embedded.yaml").string();
  o.rooms = {{"bedroom", {3}}};
  o.modes = {Refresh::kOnce, Refresh::kObject};
  o.latency_repeats = 1;
  o.throughput_batch = 3;
  o.train_batch = 0;
  const auto r = run_bench(o, nullptr);
  ASSERT_GT(r["gemm_best_gflop_per_s"].get<double>(), 0.0);
  ASSERT_EQ(r["sampling"].size(), 4u);
  for (const auto& s : r["sampling"]) {
    ASSERT_TRUE(s.contains("gflop_per_s")) << s.dump();
    EXPECT_GT(s["gflop_per_s"].get<double>(), 0.0);
    EXPECT_GT(s["of_gemm_rate"].get<double>(), 0.0);
  }
  // Rows: once batch 1, once batch 3, object batch 1, object batch 3.
  const auto& s = r["sampling"];
  for (int m = 0; m < 2; ++m) {
    EXPECT_NEAR(s[2 * m]["gflop_per_layout"].get<double>(),
                s[2 * m + 1]["gflop_per_layout"].get<double>(),
                1e-9 * s[2 * m]["gflop_per_layout"].get<double>());
  }
  // object refreshes the encoder per object: more work than once.
  EXPECT_GT(s[2]["gflop_per_layout"].get<double>(), s[0]["gflop_per_layout"].get<double>());
}

TEST(Bench, EveryPanelFormGetsItsOwnRowsAndPanels) {
  BenchOptions o;
  o.network_config =
      (std::filesystem::path(COFS_SOURCE_DIR) / "configs" / "embedded.yaml").string();
  o.rooms = {{"bedroom", {2}}};
  o.modes = {Refresh::kOnce};
  o.latency_repeats = 1;
  o.throughput_batch = 0;
  o.train_batch = 0;
  o.panels = {"float", "half"};
  const auto r = run_bench(o, nullptr);
  ASSERT_EQ(r["sampling"].size(), 2u);
  EXPECT_EQ(r["sampling"][0]["panels"], "float");
  EXPECT_EQ(r["sampling"][0]["panels_used"], "float");
  EXPECT_EQ(r["sampling"][1]["panels"], "half");
  EXPECT_EQ(r["sampling"][1]["panels_used"], packed_linear_uses_avx2() ? "binary16" : "float");
  EXPECT_TRUE(packed_half_enabled() || !packed_linear_uses_avx2()) << "bench left half panels off";
  o.panels = {"fp8"};
  EXPECT_THROW(run_bench(o, nullptr), InputError);
}

}  // namespace
}  // namespace cofs
