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
#include "train/train_fixtures.h"
#include "train/trainer.h"

namespace cofs {
namespace {

using namespace test;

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
  EXPECT_THROW(TrainConfig::from_yaml_text("training:\n  lr: -1\n", "t.yaml").validate(),
               InputError);
  c.apply_override("training.workers=2");
  EXPECT_EQ(c.workers, 2);
  EXPECT_THROW(TrainConfig::from_yaml_text("training:\n  ema_decay: 1\n", "t.yaml").validate(),
               InputError);
  EXPECT_THROW(TrainConfig::from_yaml_text("training:\n  workers: 0\n", "t.yaml").validate(),
               InputError);
  // Round trip through the YAML the trainer writes next to its checkpoints.
  const TrainConfig back = TrainConfig::from_yaml_text(c.to_yaml(), "back.yaml");
  EXPECT_EQ(back.to_json(), c.to_json());
  // The occupancy frame, the one list of numbers, survives it too.
  c.apply_override("network.occupancy=true");
  c.apply_override("network.occupancy_frame=-3,3,-3,3,0.05,1.5,0.05,1.5,-3.14,3.14,3.1");
  ASSERT_EQ(c.network.occupancy_frame.size(), 11u);
  EXPECT_DOUBLE_EQ(c.network.occupancy_frame[4], 0.05);
  EXPECT_EQ(TrainConfig::from_yaml_text(c.to_yaml(), "back.yaml").to_json(), c.to_json());
  EXPECT_THROW(c.apply_override("network.occupancy_frame=1,x"), InputError);
}

TEST(TrainConfigTest, LearningRateWarmsUpThenStaysOrFollowsACosine) {
  TrainConfig c;
  c.lr = 1e-3;
  c.warmup_steps = 10;
  EXPECT_DOUBLE_EQ(c.lr_at(0, 110), 1e-4);  // warm-up: (step + 1) / warmup
  EXPECT_DOUBLE_EQ(c.lr_at(9, 110), 1e-3);
  EXPECT_DOUBLE_EQ(c.lr_at(100, 110), 1e-3);  // constant: the paper
  c.apply_override("training.lr_schedule=cosine");
  c.apply_override("training.lr_final_ratio=0.1");
  EXPECT_NO_THROW(c.validate());
  EXPECT_DOUBLE_EQ(c.lr_at(9, 110), 1e-3);
  EXPECT_DOUBLE_EQ(c.lr_at(10, 110), 1e-3);
  EXPECT_NEAR(c.lr_at(60, 110), 1e-3 * 0.55, 1e-12);  // half way: (1 + 0.1) / 2
  EXPECT_NEAR(c.lr_at(110, 110), 1e-4, 1e-12);
  EXPECT_NEAR(c.lr_at(500, 110), 1e-4, 1e-12);  // held past the end
  c.lr_schedule = "step";
  EXPECT_THROW(c.validate(), InputError);
}

TEST(TrainConfigTest, YawNoiseScheduleAnnealsLinearlyThenHolds) {
  TrainConfig c;
  c.dequantize_angle_bins = 8.0;
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(0), 8.0);  // no schedule: constant
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(100000), 8.0);
  c.apply_override("data.dequantize_angle_bins_final=1");
  c.apply_override("data.dequantize_anneal_steps=700");
  EXPECT_NO_THROW(c.validate());
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(0), 8.0);
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(350), 4.5);
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(700), 1.0);
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(5000), 1.0);
  c.apply_override("data.dequantize_anneal_start=1000");  // held at 8 bins first
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(999), 8.0);
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(1350), 4.5);
  EXPECT_DOUBLE_EQ(c.dequantize_angle_bins_at(1700), 1.0);
  c.dequantize_anneal_start = -1;
  EXPECT_THROW(c.validate(), InputError);
  c.dequantize_anneal_start = 0;
  c.dequantize_anneal_steps = -1;
  EXPECT_THROW(c.validate(), InputError);
  c.dequantize_anneal_steps = 0;
  c.dequantize_angle_bins_final = 40;
  EXPECT_THROW(c.validate(), InputError);
}

TEST(TrainConfigTest, ShippedConfigsParseAndValidate) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(fs::path(COFS_SOURCE_DIR) / "configs")) {
    if (e.path().extension() != ".yaml") continue;
    const TrainConfig c = TrainConfig::from_yaml_file(e.path());
    EXPECT_NO_THROW(c.validate()) << e.path();
    EXPECT_NO_THROW(c.network.validate()) << e.path();
    if (e.path().stem() != "embedded") {
      EXPECT_EQ(c.network.d_model, 256) << e.path();  // the paper configuration
      EXPECT_EQ(c.batch_size, 128) << e.path();
    }
    ++n;
  }
  EXPECT_GE(n, 5);
}

// With `workers` threads splitting each step (training.workers), and a weight average.
void expect_resume_equals_uninterrupted(int workers, double ema_decay = 0.0) {
  runtime_init({1, 1, false});
  const fs::path data =
      make_dataset("resume_w" + std::to_string(workers) + (ema_decay > 0 ? "_ema" : ""), 5);
  TrainConfig cfg = tiny_config(data);
  cfg.network.dropout = 0.1;  // exercise the RNG too
  cfg.augment_rotation = "any";
  cfg.max_steps = 12;
  cfg.batch_size = 2;  // 3 steps per epoch: epoch boundaries inside the run
  cfg.val_every_steps = 4;
  cfg.workers = workers;
  cfg.ema_decay = ema_decay;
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
  if (ema_decay > 0) {  // the live weights too
    CofsModel la(a.meta.config), lb(b.meta.config);
    ASSERT_TRUE(load_live_weights(straight.out_dir / "last.pt", la));
    ASSERT_TRUE(load_live_weights(broken.out_dir / "last.pt", lb));
    auto pl = la->named_parameters();
    for (const auto& p : lb->named_parameters()) {
      EXPECT_TRUE(torch::equal(p.value(), *pl.find(p.key()))) << "live " << p.key();
    }
  }
  fs::remove_all(data.parent_path());
}

TEST(Trainer, InterruptedAndResumedRunEqualsUninterrupted) {
  expect_resume_equals_uninterrupted(1);
}

TEST(Trainer, InterruptedAndResumedRunEqualsUninterruptedWithTwoWorkers) {
  expect_resume_equals_uninterrupted(2);
}

TEST(Trainer, InterruptedAndResumedRunWithAWeightAverageEqualsUninterrupted) {
  expect_resume_equals_uninterrupted(1, 0.9);
}

// training.ema_decay: last.pt's weights after step s are d e_{s-1} + (1 - d) w_s, with w_s
// the live weights it keeps beside them and d = min(decay, s / (9 + s)); validation scores
// the average (best.pt holds it) and logs the live weights' NLL beside it.
TEST(Trainer, WeightAverageFollowsTheLiveWeightsAndIsWhatCheckpointsHold) {
  runtime_init({1, 1, false});
  const fs::path data = make_dataset("ema", 4);
  TrainConfig cfg = tiny_config(data);
  cfg.max_steps = 4;
  cfg.batch_size = 2;
  cfg.val_every_steps = 4;
  cfg.val_sample_rooms = 0;
  cfg.ema_decay = 0.9;
  TrainOptions o;
  o.out_dir = data.parent_path() / "run";
  o.quiet = true;
  o.stop_after_steps = 1;
  std::vector<torch::Tensor> prev_avg;
  for (int s = 1; s <= 4; ++s) {
    o.resume = s > 1;
    train_model(cfg, o);
    const LoadedModel avg = load_checkpoint(o.out_dir / "last.pt", torch::kCPU);
    CofsModel live(avg.meta.config);
    ASSERT_TRUE(load_live_weights(o.out_dir / "last.pt", live));
    std::vector<torch::Tensor> cur;
    for (const auto& p : avg.model->parameters()) cur.push_back(p.detach().clone());
    const auto lp = live->parameters();
    if (s > 1) {
      const double d = std::min(0.9, s / (9.0 + s));
      double worst = 0, moved = 0;
      for (size_t i = 0; i < cur.size(); ++i) {
        auto want = prev_avg[i] * d + lp[i] * (1 - d);
        worst = std::max(worst, (cur[i] - want).abs().max().item<double>());
        moved = std::max(moved, (cur[i] - lp[i]).abs().max().item<double>());
      }
      EXPECT_LT(worst, 1e-6) << "step " << s;
      EXPECT_GT(moved, 1e-6) << "step " << s << ": the average equals the live weights";
    }
    prev_avg = cur;
  }
  const LoadedModel best = load_checkpoint(o.out_dir / "best.pt", torch::kCPU);
  const auto bp = best.model->parameters();
  for (size_t i = 0; i < bp.size(); ++i) EXPECT_TRUE(torch::equal(bp[i], prev_avg[i]));
  CofsModel none(best.meta.config);
  EXPECT_FALSE(load_live_weights(o.out_dir / "best.pt", none));  // a sampling file
  std::ifstream log(o.out_dir / "train_log.jsonl");
  std::string line, all;
  while (std::getline(log, line)) all += line;
  EXPECT_NE(all.find("val_nll_live"), std::string::npos);
  fs::remove_all(data.parent_path());
}

// Issue 13: a checkpoint written before the first validation (best_val_nll null) resumes,
// and sampled plausibility is logged and kept in the checkpoint state.
TEST(Trainer, ResumesFromACheckpointWrittenBeforeTheFirstValidation) {
  runtime_init({1, 1, false});
  const fs::path data = make_dataset("resume_early", 4);
  TrainConfig cfg = tiny_config(data);
  cfg.max_steps = 6;
  cfg.batch_size = 2;
  cfg.val_every_steps = 4;
  cfg.val_sample_rooms = 2;
  TrainOptions o;
  o.out_dir = data.parent_path() / "run";
  o.quiet = true;
  o.stop_after_steps = 2;  // before the validation at step 4
  EXPECT_TRUE(train_model(cfg, o).interrupted);
  o.resume = true;
  o.stop_after_steps = 0;
  const TrainResult r = train_model(cfg, o);
  EXPECT_EQ(r.steps, 6);
  std::ifstream log(o.out_dir / "train_log.jsonl");
  std::string line, all;
  while (std::getline(log, line)) all += line;
  EXPECT_NE(all.find("val_orientation"), std::string::npos);
  EXPECT_NE(all.find("val_collision_flagging_rooms"), std::string::npos);
  EXPECT_NE(all.find("val_place_nightstand_near_bed_rooms"), std::string::npos);  // seed-7 rooms
  EXPECT_NE(all.find("val_angle"), std::string::npos);
  EXPECT_NE(all.find("train_translation"), std::string::npos);
  const ModelMeta meta = read_checkpoint_meta(o.out_dir / "last.pt");
  EXPECT_NE(meta.train_state.find("best_implausibility"), std::string::npos);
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
