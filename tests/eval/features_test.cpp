// Feature networks: clean-fid's PIL-bicubic resize against PIL itself (fixture), and
// TorchScript feature networks built here in C++ (a custom one, an Inception-shaped one
// with a `layers` submodule, and broken ones).
#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>

#include <filesystem>

#include "core/error.h"
#include "core/file_io.h"
#include "eval/features.h"
#include "eval_test_util.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;

TEST(Resize, MatchesPilBicubicFloatResize) {
  const auto ref = nlohmann::json::parse(
      read_file(std::string(COFS_FIXTURES) + "/eval/reference.json"))["resize"];
  Image img;
  img.width = ref["w"];
  img.height = ref["h"];
  for (const auto& v : ref["rgb"]) img.rgb.push_back(v.get<uint8_t>());
  for (const char* which : {"up", "down"}) {
    const auto& r = ref[which];
    const auto out = resize_bicubic_pil(img, r["w"], r["h"]);
    ASSERT_EQ(out.size(), r["planar"].size()) << which;
    double worst = 0;
    for (size_t i = 0; i < out.size(); ++i)
      worst = std::max(worst, std::fabs(out[i] - r["planar"][i].get<double>()));
    EXPECT_LT(worst, 2e-3) << which;
  }
  // A constant image stays constant (normalised weights).
  Image flat;
  flat.width = flat.height = 8;
  flat.rgb.assign(8 * 8 * 3, 200);
  for (float v : resize_bicubic_pil(flat, 13, 5)) EXPECT_NEAR(v, 200.0f, 1e-3f);
  EXPECT_THROW(resize_bicubic_pil(Image{}, 4, 4), InputError);
  EXPECT_THROW(resize_bicubic_pil(flat, 0, 4), InputError);
}

std::vector<Image> colour_images() {
  std::vector<Image> imgs;
  for (int i = 0; i < 5; ++i) {
    Image im;
    im.width = 20;
    im.height = 12;
    im.rgb.resize(20 * 12 * 3);
    for (size_t p = 0; p < im.rgb.size(); ++p)
      im.rgb[p] = static_cast<uint8_t>((p % 3 == 0 ? 40 * i : 10 + i) % 256);
    imgs.push_back(std::move(im));
  }
  return imgs;
}

TEST(FeatureNet, CustomTorchScriptModule) {
  test::TempDir dir;
  const fs::path path = dir.path() / "feat.pt";
  test::save_mean_feature_net(path, 4);
  FeatureExtractor fx = FeatureExtractor::custom(path);
  EXPECT_FALSE(fx.is_inception());
  EXPECT_NE(fx.description().find("NOT Inception"), std::string::npos);
  const auto imgs = colour_images();
  const FeatureMatrix f = fx.extract(imgs, 2);
  ASSERT_EQ(f.rows, 5);
  ASSERT_EQ(f.cols, 4);
  // The net: per-channel means (0..255) times a fixed (3, 4) matrix w[c][j] = c + 1 + j.
  for (int i = 0; i < 5; ++i) {
    const double r = (40.0 * i), g = 10.0 + i, b = 10.0 + i;
    for (int j = 0; j < 4; ++j)
      EXPECT_NEAR(f.row(i)[j], r * (1 + j) + g * (2 + j) + b * (3 + j), 1e-2);
  }
}

TEST(FeatureNet, InceptionShapedModuleGetsCleanFidPreprocessing) {
  test::TempDir dir;
  // A module with a `layers` submodule returning the per-channel means of its input:
  // for a flat 200 image the input must be (200 - 128) / 128 at 299 x 299.
  torch::jit::Module layers("Layers");
  layers.define(R"(
def forward(self, x):
    assert x.size(2) == 299 and x.size(3) == 299
    return torch.mean(x, dim=[2, 3]).unsqueeze(2).unsqueeze(3)
)");
  torch::jit::Module m("FakeInception");
  m.register_module("layers", layers);
  m.define("def forward(self, x):\n    return self.layers.forward(x)\n");
  const fs::path path = dir.path() / "inception.pt";
  m.save(path.string());
  FeatureExtractor fx = FeatureExtractor::inception(path);
  EXPECT_TRUE(fx.is_inception());
  Image flat;
  flat.width = flat.height = 256;
  flat.rgb.assign(256 * 256 * 3, 200);
  const FeatureMatrix f = fx.extract({flat, flat}, 8);
  ASSERT_EQ(f.rows, 2);
  ASSERT_EQ(f.cols, 3);
  for (float v : f.data) EXPECT_NEAR(v, (200.0 - 128.0) / 128.0, 1e-4);
}

TEST(FeatureNet, BadFilesAndOutputsAreInputErrors) {
  test::TempDir dir;
  EXPECT_THROW(FeatureExtractor::custom(dir.path() / "missing.pt"), InputError);
  write_file_atomic(dir.path() / "junk.pt", "not a module");
  EXPECT_THROW(FeatureExtractor::custom(dir.path() / "junk.pt"), InputError);
  // A TorchScript module without `layers` is not clean-fid's Inception.
  const fs::path feat = dir.path() / "feat.pt";
  test::save_mean_feature_net(feat, 2);
  EXPECT_THROW(FeatureExtractor::inception(feat), InputError);
  // A network returning one number per batch.
  torch::jit::Module bad("Bad");
  bad.define("def forward(self, x):\n    return torch.sum(x)\n");
  bad.save((dir.path() / "bad.pt").string());
  FeatureExtractor fx = FeatureExtractor::custom(dir.path() / "bad.pt");
  EXPECT_THROW(fx.extract(colour_images(), 2), InputError);
}

}  // namespace
}  // namespace cofs
