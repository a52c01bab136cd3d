// Image features for FID/KID: clean-fid's Inception-v3 (the TorchScript
// `inception-2015-12-05.pt`) or any TorchScript feature network, plus the PIL-like
// resize clean-fid applies first.
//
// clean-fid ("clean" mode): each RGB image is resized per channel as a float image
// ('F' mode) with PIL's bicubic filter to 299x299, unquantised (values stay 0..255
// floats); the network input is (x - 128) / 128 and the 2048-d pool feature is
// `base.layers.forward(x)` viewed as (N, 2048) (cleanfid/inception_torchscript.py,
// InceptionV3W with resize_inside=False). A custom network (`--feature-net`) gets the
// images as (N, 3, H, W) floats 0..255 at the render size and returns (N, F).
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "eval/metrics.h"
#include "render/render.h"

namespace cofs {

// PIL's Image.resize(..., BICUBIC) of each channel of an RGB image as a float image:
// separable, antialiased when shrinking (support scaled by the shrink factor), weights
// normalised per output pixel. Returns planar (3, out_h, out_w) floats in 0..255.
std::vector<float> resize_bicubic_pil(const Image& img, int out_w, int out_h);
// Same on planar (channels, h, w) floats.
std::vector<float> resize_bicubic_pil(const std::vector<float>& planar, int channels, int w, int h,
                                      int out_w, int out_h);

class FeatureExtractor {
 public:
  // clean-fid's inception-2015-12-05.pt (checked: it must have a `layers` submodule).
  static FeatureExtractor inception(const std::filesystem::path& path);
  // Any TorchScript module (N, 3, H, W) 0..255 -> (N, F).
  static FeatureExtractor custom(const std::filesystem::path& path);
  FeatureExtractor(FeatureExtractor&&) noexcept;
  FeatureExtractor& operator=(FeatureExtractor&&) noexcept;
  ~FeatureExtractor();

  bool is_inception() const;
  std::string description() const;  // for the report: which network, which preprocessing
  // Features of the images, `batch` at a time. Throws InputError when the network's
  // output is not (N, F).
  FeatureMatrix extract(const std::vector<Image>& images, int batch = 32,
                        const std::string& progress_label = "");

 private:
  struct Impl;
  explicit FeatureExtractor(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// How to get the Inception file, for messages when it is missing.
std::string inception_download_hint();

}  // namespace cofs
