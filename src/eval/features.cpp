// Feature networks for FID/KID (see features.h).
#include "eval/features.h"

#include <torch/script.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/progress.h"

namespace cofs {

namespace {

// PIL's bicubic kernel (a = -0.5), support 2.
double bicubic(double x) {
  constexpr double a = -0.5;
  x = std::fabs(x);
  if (x < 1.0) return ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0;
  if (x < 2.0) return (((x - 5.0) * x + 8.0) * x - 4.0) * a;
  return 0.0;
}

// PIL's precompute_coeffs for a full-box resize of in_size -> out_size: for each output
// pixel the first input index and the normalised weights.
struct Coeffs {
  std::vector<int> first;
  std::vector<std::vector<double>> w;
};

Coeffs precompute(int in_size, int out_size) {
  const double scale = static_cast<double>(in_size) / out_size;
  const double filterscale = std::max(scale, 1.0);
  const double support = 2.0 * filterscale;
  const double ss = 1.0 / filterscale;
  Coeffs c;
  c.first.resize(static_cast<size_t>(out_size));
  c.w.resize(static_cast<size_t>(out_size));
  for (int xx = 0; xx < out_size; ++xx) {
    const double center = (xx + 0.5) * scale;
    int xmin = static_cast<int>(center - support + 0.5);
    if (xmin < 0) xmin = 0;
    int xmax = static_cast<int>(center + support + 0.5);
    if (xmax > in_size) xmax = in_size;
    std::vector<double> k(static_cast<size_t>(std::max(0, xmax - xmin)));
    double ww = 0;
    for (int x = 0; x < xmax - xmin; ++x) {
      k[static_cast<size_t>(x)] = bicubic((x + xmin - center + 0.5) * ss);
      ww += k[static_cast<size_t>(x)];
    }
    if (ww != 0) {
      for (auto& v : k) v /= ww;
    }
    c.first[static_cast<size_t>(xx)] = xmin;
    c.w[static_cast<size_t>(xx)] = std::move(k);
  }
  return c;
}

}  // namespace

std::vector<float> resize_bicubic_pil(const std::vector<float>& planar, int channels, int w, int h,
                                      int out_w, int out_h) {
  if (channels < 1 || w < 1 || h < 1 || out_w < 1 || out_h < 1 ||
      planar.size() !=
          static_cast<size_t>(channels) * static_cast<size_t>(w) * static_cast<size_t>(h)) {
    throw InputError("resize: bad image shape " + std::to_string(channels) + "x" +
                     std::to_string(h) + "x" + std::to_string(w) + " (" +
                     std::to_string(planar.size()) + " values) -> " + std::to_string(out_h) + "x" +
                     std::to_string(out_w));
  }
  const Coeffs cx = precompute(w, out_w), cy = precompute(h, out_h);
  std::vector<float> tmp(static_cast<size_t>(channels) * h * out_w);
  std::vector<float> out(static_cast<size_t>(channels) * out_h * out_w);
  for (int c = 0; c < channels; ++c) {
    const float* src = planar.data() + static_cast<size_t>(c) * h * w;
    float* mid = tmp.data() + static_cast<size_t>(c) * h * out_w;
    // Horizontal pass first, then vertical, as PIL (float intermediates).
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < out_w; ++x) {
        const auto& k = cx.w[static_cast<size_t>(x)];
        const float* p = src + static_cast<size_t>(y) * w + cx.first[static_cast<size_t>(x)];
        double s = 0;
        for (size_t i = 0; i < k.size(); ++i) s += p[i] * k[i];
        mid[static_cast<size_t>(y) * out_w + x] = static_cast<float>(s);
      }
    }
    float* dst = out.data() + static_cast<size_t>(c) * out_h * out_w;
    for (int y = 0; y < out_h; ++y) {
      const auto& k = cy.w[static_cast<size_t>(y)];
      const int y0 = cy.first[static_cast<size_t>(y)];
      for (int x = 0; x < out_w; ++x) {
        double s = 0;
        for (size_t i = 0; i < k.size(); ++i)
          s += mid[(static_cast<size_t>(y0) + i) * out_w + x] * k[i];
        dst[static_cast<size_t>(y) * out_w + x] = static_cast<float>(s);
      }
    }
  }
  return out;
}

std::vector<float> resize_bicubic_pil(const Image& img, int out_w, int out_h) {
  if (img.width < 1 || img.height < 1 ||
      img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3) {
    throw InputError("resize: image of " + std::to_string(img.width) + "x" +
                     std::to_string(img.height) + " has " + std::to_string(img.rgb.size()) +
                     " bytes");
  }
  const size_t n = static_cast<size_t>(img.width) * img.height;
  std::vector<float> planar(3 * n);
  for (size_t i = 0; i < n; ++i) {
    for (size_t c = 0; c < 3; ++c) planar[c * n + i] = img.rgb[3 * i + c];
  }
  return resize_bicubic_pil(planar, 3, img.width, img.height, out_w, out_h);
}

std::string inception_download_hint() {
  return "FID/KID need clean-fid's Inception-v3 TorchScript file inception-2015-12-05.pt "
         "(https://nvlabs-fi-cdn.nvidia.com/stylegan2-ada-pytorch/pretrained/metrics/"
         "inception-2015-12-05.pt, "
         "the file clean-fid downloads); pass it with --inception FILE";
}

struct FeatureExtractor::Impl {
  torch::jit::Module module;
  torch::jit::Module layers;  // Inception: the `layers` submodule
  bool inception = false;
  std::string path;
};

FeatureExtractor::FeatureExtractor(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FeatureExtractor::FeatureExtractor(FeatureExtractor&&) noexcept = default;
FeatureExtractor& FeatureExtractor::operator=(FeatureExtractor&&) noexcept = default;
FeatureExtractor::~FeatureExtractor() = default;

namespace {

torch::jit::Module load_script(const std::filesystem::path& path) {
  if (!std::filesystem::exists(path)) throw InputError(path.string() + ": no such file");
  try {
    auto m = torch::jit::load(path.string(), torch::kCPU);
    m.eval();
    return m;
  } catch (const c10::Error& e) {
    std::string msg = e.what_without_backtrace();
    msg = msg.substr(0, msg.find('\n'));
    throw InputError(path.string() + ": not a TorchScript module (" + msg + ")");
  }
}

}  // namespace

FeatureExtractor FeatureExtractor::inception(const std::filesystem::path& path) {
  auto impl = std::make_unique<Impl>();
  impl->module = load_script(path);
  impl->path = path.string();
  impl->inception = true;
  if (!impl->module.hasattr("layers")) {
    throw InputError(path.string() +
                     ": no `layers` submodule: not clean-fid's inception-2015-12-05.pt");
  }
  impl->layers = impl->module.attr("layers").toModule();
  return FeatureExtractor(std::move(impl));
}

FeatureExtractor FeatureExtractor::custom(const std::filesystem::path& path) {
  auto impl = std::make_unique<Impl>();
  impl->module = load_script(path);
  impl->path = path.string();
  return FeatureExtractor(std::move(impl));
}

bool FeatureExtractor::is_inception() const {
  return impl_->inception;
}

std::string FeatureExtractor::description() const {
  if (impl_->inception) {
    return "Inception-v3 pool features (2048-d) of clean-fid's " + impl_->path +
           "; clean-fid preprocessing: PIL-bicubic float resize to 299x299, (x - 128) / 128";
  }
  return "custom TorchScript feature network " + impl_->path +
         " on the 0..255 renders at their size: NOT Inception, values do not compare with "
         "published FID/KID";
}

FeatureMatrix FeatureExtractor::extract(const std::vector<Image>& images, int batch,
                                        const std::string& label) {
  if (batch < 1) throw InputError("feature batch size must be >= 1");
  torch::NoGradGuard ng;
  FeatureMatrix out;
  std::unique_ptr<Progress> progress;
  if (!label.empty())
    progress = std::make_unique<Progress>(label, static_cast<int64_t>(images.size()));
  for (size_t start = 0; start < images.size(); start += static_cast<size_t>(batch)) {
    const size_t end = std::min(images.size(), start + static_cast<size_t>(batch));
    std::vector<torch::Tensor> xs;
    for (size_t i = start; i < end; ++i) {
      const Image& img = images[i];
      if (impl_->inception) {
        auto v = resize_bicubic_pil(img, 299, 299);
        xs.push_back(torch::from_blob(v.data(), {3, 299, 299}, torch::kFloat32).clone());
      } else {
        if (img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3 || img.width < 1) {
          throw InputError("features: image " + std::to_string(i) + " has a bad size");
        }
        auto t = torch::from_blob(const_cast<uint8_t*>(img.rgb.data()), {img.height, img.width, 3},
                                  torch::kUInt8);
        xs.push_back(t.permute({2, 0, 1}).to(torch::kFloat32).contiguous());
      }
    }
    torch::Tensor x = torch::stack(xs);
    torch::Tensor f;
    try {
      if (impl_->inception) {
        f = impl_->layers.forward({(x - 128.0) / 128.0}).toTensor();
      } else {
        f = impl_->module.forward({x}).toTensor();
      }
    } catch (const c10::Error& e) {
      std::string msg = e.what_without_backtrace();
      throw InputError(impl_->path + ": the feature network failed on a batch of shape " +
                       c10::str(x.sizes()) + ": " + msg.substr(0, msg.find('\n')));
    }
    const int64_t n = static_cast<int64_t>(end - start);
    if (f.dim() < 2 || f.size(0) != n) {
      throw InputError(impl_->path + ": the feature network returned shape " + c10::str(f.sizes()) +
                       " for " + std::to_string(n) + " images; expected (N, F)");
    }
    f = f.reshape({n, -1}).to(torch::kFloat32).contiguous();
    if (out.cols == 0) out.cols = f.size(1);
    if (f.size(1) != out.cols)
      throw InputError(impl_->path + ": feature width changed between batches");
    out.data.insert(out.data.end(), f.data_ptr<float>(), f.data_ptr<float>() + f.numel());
    out.rows += n;
    if (progress) progress->update(n);
  }
  if (progress) progress->finish();
  return out;
}

}  // namespace cofs
