// The real-vs-generated classifier on tiny images: split sizes, repeats, ImageNet-style
// weights loaded from a pickled state dict, and bad weights.
#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/serialize.h>
#include <torch/torch.h>

#include "core/error.h"
#include "core/file_io.h"
#include "eval/cas.h"
#include "eval_test_util.h"

namespace cofs {
namespace {

std::vector<Image> images(int n, uint8_t value) {
  std::vector<Image> v;
  for (int i = 0; i < n; ++i) {
    Image im;
    im.width = im.height = 64;
    im.rgb.assign(64 * 64 * 3, static_cast<uint8_t>(value + i));
    v.push_back(std::move(im));
  }
  return v;
}

CasOptions tiny() {
  CasOptions o;
  o.epochs = 2;
  o.repeats = 2;
  o.batch_size = 8;
  o.image_size = 64;
  o.quiet = true;
  return o;
}

TEST(Cas, SplitsAndRepeats) {
  const auto real_train = images(10, 200), real_test = images(3, 200), gen = images(8, 10);
  const CasResult r = classification_accuracy(real_train, real_test, gen, tiny());
  EXPECT_EQ(r.train_per_class, 4);  // min(10 real, 8 / 2 generated)
  EXPECT_EQ(r.test_per_class, 3);   // min(3 real, 4 generated)
  ASSERT_EQ(r.accuracies.size(), 2u);
  for (double a : r.accuracies) {
    EXPECT_GE(a, 0.0);
    EXPECT_LE(a, 1.0);
  }
  EXPECT_EQ(r.steps_per_repeat, 2);  // 2 epochs of one batch of 8
  EXPECT_GT(r.last_epoch_loss, 0.0);
  EXPECT_FALSE(r.pretrained);
  EXPECT_NE(r.weights.find("scratch"), std::string::npos);
  EXPECT_EQ(cas_real_train_needed(10, 8), 4);
  EXPECT_EQ(cas_real_train_needed(2, 8), 2);
  EXPECT_THROW(classification_accuracy(real_train, real_test, images(1, 10), tiny()), InputError);
  CasOptions bad = tiny();
  bad.image_size = 32;
  EXPECT_THROW(classification_accuracy(real_train, real_test, gen, bad), InputError);
}

// torchvision's alexnet feature shapes, keyed as its state dict.
c10::Dict<std::string, at::Tensor> alexnet_features_dict(bool wrong_shape = false) {
  c10::Dict<std::string, at::Tensor> d;
  const std::vector<std::pair<int, std::vector<int64_t>>> convs = {
      {0, {64, 3, 11, 11}}, {3, {192, 64, 5, 5}}, {6, {384, 192, 3, 3}}, {8, {256, 384, 3, 3}}, {10, {256, 256, 3, 3}}};
  for (const auto& [i, shape] : convs) {
    auto s = shape;
    if (wrong_shape && i == 3) s[1] = 32;
    d.insert("features." + std::to_string(i) + ".weight", torch::full(s, 0.001f));
    d.insert("features." + std::to_string(i) + ".bias", torch::zeros({shape[0]}));
  }
  d.insert("classifier.6.weight", torch::zeros({1000, 4096}));  // ignored
  return d;
}

TEST(Cas, LoadsStateDictWeightsAndRejectsBadOnes) {
  test::TempDir dir;
  const auto path = dir.path() / "alexnet.pt";
  {
    const auto bytes = torch::pickle_save(alexnet_features_dict());
    write_file_atomic(path, std::string(bytes.begin(), bytes.end()));
  }
  CasOptions o = tiny();
  o.repeats = 1;
  o.epochs = 1;
  o.alexnet_weights = path;
  const auto real = images(4, 200), gen = images(4, 10);
  const CasResult r = classification_accuracy(real, real, gen, o);
  EXPECT_TRUE(r.pretrained);
  EXPECT_EQ(r.weights, path.string());

  const auto bad = dir.path() / "bad.pt";
  {
    const auto bytes = torch::pickle_save(alexnet_features_dict(true));
    write_file_atomic(bad, std::string(bytes.begin(), bytes.end()));
  }
  o.alexnet_weights = bad;
  EXPECT_THROW(classification_accuracy(real, real, gen, o), InputError);
  write_file_atomic(dir.path() / "junk.pt", "junk");
  o.alexnet_weights = dir.path() / "junk.pt";
  EXPECT_THROW(classification_accuracy(real, real, gen, o), InputError);
  o.alexnet_weights = dir.path() / "missing.pt";
  EXPECT_THROW(classification_accuracy(real, real, gen, o), InputError);
}

TEST(Cas, LoadsTorchScriptWeights) {
  // A TorchScript module with torchvision's parameter names (features.<i>.weight/bias),
  // as torch.jit.script(torchvision.models.alexnet(...)) has them.
  test::TempDir dir;
  torch::jit::Module features("Features");
  for (const auto& entry : alexnet_features_dict()) {
    const std::string k = entry.key();
    const at::Tensor t = entry.value();
    if (k.rfind("features.", 0) != 0) continue;
    const std::string idx = k.substr(9, k.find('.', 9) - 9), name = k.substr(k.find('.', 9) + 1);
    if (!features.hasattr(idx)) {
      torch::jit::Module conv("Conv" + idx);
      features.register_module(idx, conv);
    }
    features.attr(idx).toModule().register_parameter(name, t, false);
  }
  torch::jit::Module net("AlexNet");
  net.register_module("features", features);
  net.define("def forward(self, x):\n    return x\n");
  const auto path = dir.path() / "alexnet_script.pt";
  net.save(path.string());
  CasOptions o = tiny();
  o.repeats = 1;
  o.epochs = 1;
  o.alexnet_weights = path;
  const auto real = images(4, 200), gen = images(4, 10);
  EXPECT_TRUE(classification_accuracy(real, real, gen, o).pretrained);
}

}  // namespace
}  // namespace cofs
