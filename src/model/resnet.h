// The boundary encoder g_psi: a ResNet-18 trained from scratch (as ATISS and the paper)
// on the 1-channel floor mask, whose pooled feature is projected to d_model. `width` is
// the base width (64 = the standard ResNet-18, 11.2M parameters before the projection);
// smaller widths give the embedded configurations.
#pragma once

#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <mutex>
#include <vector>

namespace cofs {

class BasicBlockImpl : public torch::nn::Module {
 public:
  BasicBlockImpl(int64_t in, int64_t out, int64_t stride);
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Sequential downsample{nullptr};  // empty when shapes match
};
TORCH_MODULE(BasicBlock);

class ResNet18Impl : public torch::nn::Module {
 public:
  ResNet18Impl(int64_t in_channels, int64_t width, int64_t out_features);
  // x (B, in_channels, H, W) -> (B, out_features)
  torch::Tensor forward(const torch::Tensor& x);
  // forward() in eval mode without autograd, on the CPU in float: through oneDNN
  // (LibTorch's mkldnn ops; at batch 1 LibTorch's own convolution choice is its slower
  // im2col path) with every BatchNorm folded into its convolution and the weights
  // reordered once, again whenever a weight or BatchNorm statistic changes. Equal to
  // forward() up to float rounding; forward() itself where oneDNN is missing.
  torch::Tensor forward_eval(const torch::Tensor& x);

  torch::nn::Conv2d conv1{nullptr};  // 7x7 stride 2
  torch::nn::BatchNorm2d bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};
  torch::nn::Linear fc{nullptr};  // (out_features, 8 width)

 private:
  struct FoldedConv {
    torch::Tensor weight;  // oneDNN-reordered, BatchNorm folded in
    torch::Tensor bias;    // (out) dense
    int64_t stride = 1, padding = 0;
    int64_t macs_per_output = 0;  // in channels x kernel height x kernel width
  };
  // The (conv, BatchNorm) pairs in forward order: conv1, then per block conv1, conv2
  // and the downsample's.
  std::vector<std::pair<torch::nn::Conv2d, torch::nn::BatchNorm2d>> conv_bn_pairs();
  std::vector<int64_t> fold_key();  // data pointers and version counters of all they read
  std::mutex fold_mu_;
  std::vector<FoldedConv> folded_;
  std::vector<int64_t> folded_key_;
};
TORCH_MODULE(ResNet18);

}  // namespace cofs
