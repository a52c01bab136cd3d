// The real-vs-generated classifier on tiny images: split sizes, repeats, ImageNet-style
// weights loaded from a pickled state dict, and bad weights; the small CPU net, presets,
// and the shuffled-position negatives of the sanity check. (That the classifier learns
// ground truth vs shuffled renders: cas_slow_test.cpp.)
#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/serialize.h>
#include <torch/torch.h>

#include <algorithm>

#include "core/error.h"
#include "core/file_io.h"
#include "eval/cas.h"
#include "eval_test_util.h"
#include "layout/room_type.h"
#include "synth/synth.h"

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

TEST(Cas, SmallNetLearnsAnEasySplit) {
  // Bright vs dark images: any classifier that learns at all gets them right.
  CasOptions o = cas_cpu_options();
  o.repeats = 1;
  o.epochs = 8;
  o.batch_size = 4;
  o.image_size = 32;
  o.quiet = true;
  const auto real = images(8, 200), gen = images(16, 10);
  const CasResult r = classification_accuracy(real, real, gen, o);
  EXPECT_EQ(r.train_per_class, 8);
  EXPECT_DOUBLE_EQ(r.accuracy.mean, 1.0);
  EXPECT_LT(r.last_epoch_loss, 0.5);
  EXPECT_FALSE(r.pretrained);
}

TEST(Cas, PresetsAndValidation) {
  const CasOptions atiss = cas_preset("atiss");
  EXPECT_EQ(atiss.net, CasNetKind::kAlexNet);
  EXPECT_EQ(atiss.epochs, 10);
  EXPECT_EQ(atiss.repeats, 10);
  EXPECT_EQ(atiss.batch_size, 256);
  EXPECT_DOUBLE_EQ(atiss.lr, 1e-4);
  EXPECT_EQ(atiss.image_size, 256);
  EXPECT_FALSE(atiss.augment);
  EXPECT_FALSE(atiss.is_atiss());  // no ImageNet weights given
  CasOptions with_weights = atiss;
  with_weights.alexnet_weights = "alexnet.pt";
  EXPECT_TRUE(with_weights.is_atiss());
  const CasOptions cpu = cas_preset("cpu");
  EXPECT_EQ(cpu.net, CasNetKind::kSmall);
  EXPECT_TRUE(cpu.augment);
  EXPECT_FALSE(cpu.is_atiss());
  EXPECT_NO_THROW(cpu.validate());
  EXPECT_NE(cpu.describe().find("small"), std::string::npos);
  EXPECT_THROW(cas_preset("fast"), InputError);
  EXPECT_EQ(parse_cas_net("small"), CasNetKind::kSmall);
  EXPECT_EQ(parse_cas_net("alexnet"), CasNetKind::kAlexNet);
  EXPECT_STREQ(cas_net_name(CasNetKind::kSmall), "small");
  EXPECT_THROW(parse_cas_net("resnet"), InputError);
  CasOptions bad = cpu;
  bad.alexnet_weights = "alexnet.pt";  // ImageNet weights only fit AlexNet
  EXPECT_THROW(bad.validate(), InputError);
  bad = cpu;
  bad.image_size = 32;  // fine for the small net, too small for AlexNet
  EXPECT_NO_THROW(bad.validate());
  bad.net = CasNetKind::kAlexNet;
  EXPECT_THROW(bad.validate(), InputError);
}

TEST(Cas, ShufflePositionsMovesEveryObjectAndKeepsTheRest) {
  const auto rooms = synth_rooms(room_type("bedroom"), 3, 20);
  const auto shuffled = cas_shuffle_positions(rooms, 5);
  ASSERT_EQ(shuffled.size(), rooms.size());
  for (size_t r = 0; r < rooms.size(); ++r) {
    const auto& a = rooms[r].objects;
    const auto& b = shuffled[r].objects;
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(shuffled[r].scene_id, rooms[r].scene_id);
    EXPECT_EQ(shuffled[r].floor.polygons.size(), rooms[r].floor.polygons.size());
    std::vector<std::pair<float, float>> pa, pb;
    for (size_t i = 0; i < a.size(); ++i) {
      EXPECT_EQ(b[i].label, a[i].label);
      EXPECT_EQ(b[i].half_size.x, a[i].half_size.x);
      EXPECT_EQ(b[i].yaw, a[i].yaw);
      EXPECT_EQ(b[i].position.y, a[i].position.y);
      if (a.size() > 1) {
        // a cyclic permutation: no object keeps its index's position
        pa.emplace_back(a[i].position.x, a[i].position.z);
        pb.emplace_back(b[i].position.x, b[i].position.z);
      }
    }
    if (a.size() > 1) {
      int kept = 0;
      for (size_t i = 0; i < a.size(); ++i) kept += pa[i] == pb[i];
      EXPECT_EQ(kept, 0) << rooms[r].scene_id;
      std::sort(pa.begin(), pa.end());
      std::sort(pb.begin(), pb.end());
      EXPECT_EQ(pa, pb);  // the same positions, permuted
    }
  }
  // Deterministic in the seed; another seed, another permutation somewhere.
  const auto again = cas_shuffle_positions(rooms, 5), other = cas_shuffle_positions(rooms, 6);
  bool differs = false;
  for (size_t r = 0; r < rooms.size(); ++r) {
    for (size_t i = 0; i < rooms[r].objects.size(); ++i) {
      EXPECT_EQ(again[r].objects[i].position.x, shuffled[r].objects[i].position.x);
      differs |= other[r].objects[i].position.x != shuffled[r].objects[i].position.x;
    }
  }
  EXPECT_TRUE(differs);
  // An object alone moves to a point of the floor's bounding box.
  Layout one = rooms[0];
  one.objects.resize(1);
  const auto moved = cas_shuffle_positions({one}, 1);
  const Bounds2 b = one.floor.bounds();
  EXPECT_GE(moved[0].objects[0].position.x, b.min_x);
  EXPECT_LE(moved[0].objects[0].position.x, b.max_x);
  EXPECT_GE(moved[0].objects[0].position.z, b.min_z);
  EXPECT_LE(moved[0].objects[0].position.z, b.max_z);
  EXPECT_NE(moved[0].objects[0].position.x, one.objects[0].position.x);
}

// torchvision's alexnet feature shapes, keyed as its state dict.
c10::Dict<std::string, at::Tensor> alexnet_features_dict(bool wrong_shape = false) {
  c10::Dict<std::string, at::Tensor> d;
  const std::vector<std::pair<int, std::vector<int64_t>>> convs = {{0, {64, 3, 11, 11}},
                                                                   {3, {192, 64, 5, 5}},
                                                                   {6, {384, 192, 3, 3}},
                                                                   {8, {256, 384, 3, 3}},
                                                                   {10, {256, 256, 3, 3}}};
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
