// Helpers of the eval tests: a temporary folder and a tiny TorchScript feature network
// (per-channel image means times a fixed matrix: not Inception).
#pragma once

#include <torch/script.h>
#include <torch/torch.h>

#include <filesystem>
#include <random>
#include <string>

namespace cofs::test {

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("cofs-eval-test-" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// (N, 3, H, W) 0..255 -> (N, F): mean over pixels, then @ w with w[c][j] = c + 1 + j.
inline void save_mean_feature_net(const std::filesystem::path& path, int64_t features) {
  torch::jit::Module m("MeanFeatures");
  auto w = torch::arange(features, torch::kFloat32).unsqueeze(0) +
           torch::arange(1, 4, torch::kFloat32).unsqueeze(1);
  m.register_parameter("w", w, false);
  m.define("def forward(self, x):\n    return torch.matmul(torch.mean(x, dim=[2, 3]), self.w)\n");
  m.save(path.string());
}

}  // namespace cofs::test
