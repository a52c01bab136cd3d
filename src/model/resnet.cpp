#include "model/resnet.h"

#include <torch/torch.h>

#include "model/flops.h"

namespace cofs {

namespace nn = torch::nn;

namespace {

nn::Conv2d conv(int64_t in, int64_t out, int64_t k, int64_t stride, int64_t pad) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, k).stride(stride).padding(pad).bias(false));
}

nn::Sequential make_layer(int64_t in, int64_t out, int64_t stride) {
  nn::Sequential s;
  s->push_back(BasicBlock(in, out, stride));
  s->push_back(BasicBlock(out, out, 1));
  return s;
}

}  // namespace

BasicBlockImpl::BasicBlockImpl(int64_t in, int64_t out, int64_t stride) {
  conv1 = register_module("conv1", conv(in, out, 3, stride, 1));
  bn1 = register_module("bn1", nn::BatchNorm2d(out));
  conv2 = register_module("conv2", conv(out, out, 3, 1, 1));
  bn2 = register_module("bn2", nn::BatchNorm2d(out));
  if (stride != 1 || in != out) {
    downsample = register_module("downsample",
                                 nn::Sequential(conv(in, out, 1, stride, 0), nn::BatchNorm2d(out)));
  }
}

torch::Tensor BasicBlockImpl::forward(const torch::Tensor& x) {
  auto y = torch::relu(bn1(conv1(x)));
  y = bn2(conv2(y));
  auto identity = downsample ? downsample->forward(x) : x;
  return torch::relu(y + identity);
}

ResNet18Impl::ResNet18Impl(int64_t in_channels, int64_t w, int64_t out_features) {
  conv1 = register_module("conv1", conv(in_channels, w, 7, 2, 3));
  bn1 = register_module("bn1", nn::BatchNorm2d(w));
  layer1 = register_module("layer1", make_layer(w, w, 1));
  layer2 = register_module("layer2", make_layer(w, 2 * w, 2));
  layer3 = register_module("layer3", make_layer(2 * w, 4 * w, 2));
  layer4 = register_module("layer4", make_layer(4 * w, 8 * w, 2));
  fc = register_module("fc", nn::Linear(8 * w, out_features));
  for (auto& m : modules(/*include_self=*/false)) {
    if (auto* c = m->as<nn::Conv2d>()) {
      nn::init::kaiming_normal_(c->weight, 0.0, torch::kFanOut, torch::kReLU);
    }
  }
}

torch::Tensor ResNet18Impl::forward(const torch::Tensor& x) {
  auto y = torch::relu(bn1(conv1(x)));                                        // (B, w, H/2, W/2)
  y = torch::max_pool2d(y, /*kernel=*/3, /*stride=*/2, /*padding=*/1);        // (B, w, H/4, W/4)
  y = layer4->forward(layer3->forward(layer2->forward(layer1->forward(y))));  // (B, 8w, H/32, W/32)
  y = torch::adaptive_avg_pool2d(y, {1, 1}).flatten(1);                       // (B, 8w)
  return fc(y);                                                               // (B, out_features)
}

}  // namespace cofs

namespace cofs {

std::vector<std::pair<nn::Conv2d, nn::BatchNorm2d>> ResNet18Impl::conv_bn_pairs() {
  std::vector<std::pair<nn::Conv2d, nn::BatchNorm2d>> pairs = {{conv1, bn1}};
  for (auto* layer : {&layer1, &layer2, &layer3, &layer4}) {
    for (size_t k = 0; k < (*layer)->size(); ++k) {
      auto* b = (*layer)[k]->as<BasicBlock>();
      pairs.emplace_back(b->conv1, b->bn1);
      pairs.emplace_back(b->conv2, b->bn2);
      if (b->downsample) {
        pairs.emplace_back(std::dynamic_pointer_cast<nn::Conv2dImpl>(b->downsample[0]),
                           std::dynamic_pointer_cast<nn::BatchNorm2dImpl>(b->downsample[1]));
      }
    }
  }
  return pairs;
}

std::vector<int64_t> ResNet18Impl::fold_key() {
  std::vector<int64_t> key;
  for (auto& [c, bn] : conv_bn_pairs()) {
    for (const torch::Tensor* t :
         {&c->weight, &bn->weight, &bn->bias, &bn->running_mean, &bn->running_var}) {
      key.push_back(reinterpret_cast<int64_t>(t->data_ptr()));
      key.push_back(static_cast<int64_t>(t->_version()));
    }
  }
  return key;
}

torch::Tensor ResNet18Impl::forward_eval(const torch::Tensor& x) {
  if (!at::hasMKLDNN() || !x.device().is_cpu() || x.scalar_type() != torch::kFloat ||
      is_training() || torch::GradMode::is_enabled())
    return forward(x);
  std::vector<FoldedConv> folded;
  {
    std::lock_guard<std::mutex> lock(fold_mu_);
    std::vector<int64_t> key = fold_key();
    if (key != folded_key_) {
      folded_.clear();
      for (auto& [c, bn] : conv_bn_pairs()) {
        FoldedConv f;
        f.stride = c->options.stride()->at(0);
        f.padding = c10::get<torch::ExpandingArray<2>>(c->options.padding())->at(0);
        f.macs_per_output = c->weight.numel() / c->weight.size(0);
        auto scale = bn->weight / torch::sqrt(bn->running_var + bn->options.eps());  // (out)
        auto w = (c->weight * scale.view({-1, 1, 1, 1})).contiguous();
        f.bias = (bn->bias - bn->running_mean * scale).contiguous();
        f.weight = at::mkldnn_reorder_conv2d_weight(w.to_mkldnn(), {f.padding, f.padding},
                                                    {f.stride, f.stride}, {1, 1}, 1);
        folded_.push_back(std::move(f));
      }
      folded_key_ = std::move(key);
    }
    folded = folded_;
  }
  size_t i = 0;
  auto conv = [&](const torch::Tensor& in) {
    const FoldedConv& f = folded[i++];
    auto out = at::mkldnn_convolution(in, f.weight, f.bias, {f.padding, f.padding},
                                      {f.stride, f.stride}, {1, 1}, 1);
    count_flops(2.0 * static_cast<double>(out.numel()) * static_cast<double>(f.macs_per_output));
    return out;
  };
  auto y = torch::relu(conv(x.contiguous().to_mkldnn()));  // (B, w, H/2, W/2)
  y = torch::max_pool2d(y, 3, 2, 1);                       // (B, w, H/4, W/4)
  for (auto* layer : {&layer1, &layer2, &layer3, &layer4}) {
    for (size_t k = 0; k < (*layer)->size(); ++k) {
      auto* b = (*layer)[k]->as<BasicBlock>();
      auto out = torch::relu(conv(y));
      out = conv(out);
      auto identity = b->downsample ? conv(y) : y;
      y = torch::relu(out + identity);
    }
  }
  auto pooled = torch::adaptive_avg_pool2d(y, {1, 1}).to_dense().flatten(1);  // (B, 8w)
  count_flops(2.0 * static_cast<double>(pooled.numel()) * static_cast<double>(fc->weight.size(0)));
  return fc(pooled);  // (B, out_features)
}

}  // namespace cofs
