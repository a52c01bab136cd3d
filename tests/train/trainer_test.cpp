// Training: config parsing, a tiny model overfitting a handful of synthetic rooms, exact
// resume after an interruption, and transfer learning with --init-from.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "data/dataset.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "runtime/runtime.h"
#include "synth/synth.h"
#include "train/trainer.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;

fs::path temp_dir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("cofs_train_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}

// A small synthetic bedroom dataset; all rooms in train and val so that validation
// measures how well the rooms were memorised.
fs::path make_dataset(const std::string& name, size_t n_rooms, const std::string& room = "bedroom") {
  const fs::path dir = temp_dir(name) / "data";
  const auto rooms = synth_rooms(room_type(room), 7, n_rooms);
  write_dataset(dir, rooms, room, SplitFractions{1.0, 0.0}, 1, true);
  return dir;
}

TrainConfig tiny_config(const fs::path& data) {
  TrainConfig c;
  c.dataset = data.string();
  c.val_splits = {"train"};
  c.augment_rotation = "none";
  c.network.d_model = 64;
  c.network.value_encoding_dims = 64;
  c.network.n_heads = 4;
  c.network.d_ff = 128;
  c.network.n_encoder_layers = 1;
  c.network.n_decoder_layers = 2;
  c.network.head_hidden = 64;
  c.network.head_hidden2 = 64;
  c.network.resnet_width = 8;
  c.network.dropout = 0.0;
  c.batch_size = 8;
  c.lr = 2e-3;
  c.warmup_steps = 10;
  c.log_every = 10;
  c.checkpoint_every = 50;
  c.val_every_steps = 50;
  return c;
}

TEST(TrainConfigTest, YamlSectionsAndOverrides) {
  const std::string yaml =
      "data:\n  dataset: some/dir\n  train_splits: [train, val]\n  augment_rotation: quarter\n"
      "network:\n  d_model: 128\n  value_encoding_dims: 128\n"
      "training:\n  batch_size: 32\n  lr: 3.0e-4\n"
      "validation:\n  every_epochs: 2\n";
  TrainConfig c = TrainConfig::from_yaml_text(yaml, "t.yaml");
  EXPECT_EQ(c.dataset, "some/dir");
  EXPECT_EQ(c.train_splits, (std::vector<std::string>{"train", "val"}));
  EXPECT_EQ(c.network.d_model, 128);
  EXPECT_EQ(c.batch_size, 32);
  EXPECT_DOUBLE_EQ(c.lr, 3e-4);
  c.apply_override("training.batch_size=7");
  c.apply_override("network.n_heads=8");
  EXPECT_EQ(c.batch_size, 7);
  EXPECT_EQ(c.network.n_heads, 8);
  EXPECT_THROW(c.apply_override("training.bogus=1"), InputError);
  EXPECT_THROW(c.apply_override("training.lr=fast"), InputError);
  EXPECT_THROW(c.apply_override("no_equals_sign"), InputError);
  EXPECT_THROW(TrainConfig::from_yaml_text("training: [1, 2]", "t.yaml"), InputError);
  EXPECT_THROW(TrainConfig::from_yaml_text("training:\n  lr: -1\n", "t.yaml").validate(), InputError);
  // Round trip through the YAML the trainer writes next to its checkpoints.
  const TrainConfig back = TrainConfig::from_yaml_text(c.to_yaml(), "back.yaml");
  EXPECT_EQ(back.to_json(), c.to_json());
}

TEST(Trainer, TinyModelOverfitsAHandfulOfRooms) {
  runtime_init({1, 1, false});  // one thread: the same numbers on every run
  const fs::path data = make_dataset("overfit", 6);
  TrainConfig cfg = tiny_config(data);
  cfg.max_steps = 800;
  cfg.lr = 1e-3;
  cfg.val_every_steps = 100;
  cfg.mask_min = 0.0;
  cfg.mask_max = 1.0;
  TrainOptions opts;
  opts.out_dir = data.parent_path() / "run";
  opts.quiet = true;
  const TrainResult r = train_model(cfg, opts);
  EXPECT_EQ(r.steps, 800);
  // Validation NLL per token starts near 4.5 nats (uniform bins and classes) and was
  // 2.15 after 800 steps when this test was written (threshold with a margin).
  EXPECT_LT(r.best_val_nll, 2.6) << "val NLL " << r.best_val_nll;
  EXPECT_TRUE(fs::exists(opts.out_dir / "best.pt"));
  EXPECT_TRUE(fs::exists(opts.out_dir / "train_curves.png"));
  EXPECT_TRUE(fs::exists(opts.out_dir / "train_log.jsonl"));
  const LoadedModel m = load_checkpoint(opts.out_dir / "best.pt", torch::kCPU);
  EXPECT_EQ(m.meta.room_type, "bedroom");
  EXPECT_EQ(m.meta.object_types, room_type("bedroom").object_types);
  fs::remove_all(data.parent_path());
}

TEST(Trainer, InterruptedAndResumedRunEqualsUninterrupted) {
  runtime_init({1, 1, false});
  const fs::path data = make_dataset("resume", 5);
  TrainConfig cfg = tiny_config(data);
  cfg.network.dropout = 0.1;  // exercise the RNG too
  cfg.augment_rotation = "any";
  cfg.max_steps = 12;
  cfg.batch_size = 2;  // 3 steps per epoch: epoch boundaries inside the run
  cfg.val_every_steps = 4;
  TrainOptions straight;
  straight.out_dir = data.parent_path() / "straight";
  straight.quiet = true;
  train_model(cfg, straight);

  TrainOptions broken = straight;
  broken.out_dir = data.parent_path() / "broken";
  broken.stop_after_steps = 5;
  const TrainResult first = train_model(cfg, broken);
  EXPECT_TRUE(first.interrupted);
  EXPECT_EQ(first.steps, 5);
  broken.resume = true;
  broken.stop_after_steps = 0;
  const TrainResult second = train_model(cfg, broken);
  EXPECT_EQ(second.steps, 12);

  const LoadedModel a = load_checkpoint(straight.out_dir / "last.pt", torch::kCPU);
  const LoadedModel b = load_checkpoint(broken.out_dir / "last.pt", torch::kCPU);
  auto pa = a.model->named_parameters();
  for (const auto& p : b.model->named_parameters()) {
    EXPECT_TRUE(torch::equal(p.value(), *pa.find(p.key()))) << p.key();
  }
  fs::remove_all(data.parent_path());
}

TEST(Trainer, InitFromCopiesMatchingTensorsAndReinitialisesClassDependentOnes) {
  runtime_init({2, 1, false});
  const fs::path bed = make_dataset("transfer_bed", 4, "bedroom");
  TrainConfig cfg = tiny_config(bed);
  cfg.max_steps = 3;
  TrainOptions o;
  o.out_dir = bed.parent_path() / "bed_run";
  o.quiet = true;
  train_model(cfg, o);
  const fs::path src_ckpt = o.out_dir / "last.pt";

  const fs::path lib = make_dataset("transfer_lib", 4, "library");
  TrainConfig lcfg = tiny_config(lib);
  lcfg.max_steps = 0;
  lcfg.epochs = 1;
  lcfg.lr = 1e-12;  // the one step barely moves the weights
  lcfg.warmup_steps = 0;
  lcfg.weight_decay = 0;
  lcfg.init_from = src_ckpt.string();
  lcfg.max_objects = 13;  // same E_o / E_p shapes as the bedroom model
  TrainOptions lo;
  lo.out_dir = lib.parent_path() / "lib_run";
  lo.quiet = true;
  train_model(lcfg, lo);
  const LoadedModel src = load_checkpoint(src_ckpt, torch::kCPU);
  const LoadedModel dst = load_checkpoint(lo.out_dir / "last.pt", torch::kCPU);
  auto sp = src.model->named_parameters();
  int copied = 0;
  for (const auto& p : dst.model->named_parameters()) {
    const torch::Tensor* s = sp.find(p.key());
    ASSERT_NE(s, nullptr) << p.key();
    if (is_class_dependent_parameter(p.key())) {
      EXPECT_NE(s->sizes(), p.value().sizes()) << p.key();
      EXPECT_NEAR(p.value().std().item<double>(), 0.01, 0.004) << p.key();
    } else {
      EXPECT_TRUE(torch::allclose(*s, p.value(), 1e-5, 1e-6)) << p.key();
      ++copied;
    }
  }
  EXPECT_GT(copied, 20);
  fs::remove_all(bed.parent_path());
  fs::remove_all(lib.parent_path());
}

TEST(Trainer, BadInputIsAClearError) {
  TrainConfig cfg;
  TrainOptions o;
  o.out_dir = temp_dir("bad") / "run";
  EXPECT_THROW(train_model(cfg, o), InputError);  // no dataset
  cfg.dataset = "/nonexistent/cofs/dataset";
  EXPECT_THROW(train_model(cfg, o), InputError);
  const fs::path data = make_dataset("bad_device", 3);
  cfg = tiny_config(data);
  o.device = "tpu";
  EXPECT_THROW(train_model(cfg, o), InputError);
  fs::remove_all(data.parent_path());
}

}  // namespace
}  // namespace cofs
