// Speed of the evaluation metrics on Inception-sized inputs on this machine: one FID of
// two 500 x 2048 feature sets (two symmetric eigendecompositions of 2048 x 2048 in
// double), clean-fid's KID (100 subsets), and the PIL-bicubic resize of one 256x256
// render to 299x299 (done per image before Inception).
// Run: build/bench/bench_eval   (compare rows within one run, not across machines)
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <random>

#include "eval/features.h"
#include "eval/metrics.h"
#include "runtime/runtime.h"

namespace {

using namespace cofs;

FeatureMatrix random_features(int64_t rows, int64_t cols, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> d(0.0f, 1.0f);
  FeatureMatrix f;
  f.rows = rows;
  f.cols = cols;
  f.data.resize(static_cast<size_t>(rows * cols));
  for (auto& v : f.data) v = std::max(0.0f, d(rng));  // pool features are >= 0
  return f;
}

void BM_Fid500x2048(benchmark::State& state) {
  runtime_init({0, 1, false});
  const auto a = random_features(500, 2048, 1), b = random_features(500, 2048, 2);
  for (auto _ : state) benchmark::DoNotOptimize(fid_from_features(a, b));
}
BENCHMARK(BM_Fid500x2048)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_Kid500x2048(benchmark::State& state) {
  runtime_init({0, 1, false});
  const auto a = random_features(500, 2048, 1), b = random_features(500, 2048, 2);
  for (auto _ : state) benchmark::DoNotOptimize(kid_from_features(a, b, 100, 1000, 3));
}
BENCHMARK(BM_Kid500x2048)->Unit(benchmark::kMillisecond)->Iterations(2);

void BM_ResizeTo299(benchmark::State& state) {
  Image img;
  img.width = img.height = 256;
  img.rgb.resize(256 * 256 * 3);
  for (size_t i = 0; i < img.rgb.size(); ++i) img.rgb[i] = static_cast<uint8_t>(i * 7);
  for (auto _ : state) benchmark::DoNotOptimize(resize_bicubic_pil(img, 299, 299));
}
BENCHMARK(BM_ResizeTo299)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
