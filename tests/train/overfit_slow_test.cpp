// Slow training test: a tiny model overfits a handful of synthetic rooms.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>

#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "runtime/runtime.h"
#include "sample/sampler.h"
#include "train/train_fixtures.h"
#include "train/trainer.h"

namespace cofs {
namespace {

using namespace test;

// 800 steps at lr 1e-3 on the rooms of `data`, validated every 100, C masked 0..100%.
TrainConfig overfit_config(const fs::path& data) {
  TrainConfig cfg = tiny_config(data);
  cfg.max_steps = 800;
  cfg.lr = 1e-3;
  cfg.val_every_steps = 100;
  cfg.mask_min = 0.0;
  cfg.mask_max = 1.0;
  return cfg;
}

// Trains cfg into <data's parent>/run (quietly) and checks it ran its 800 steps.
TrainResult train_overfit(const TrainConfig& cfg, const fs::path& data, fs::path& out_dir) {
  TrainOptions opts;
  opts.out_dir = out_dir = data.parent_path() / "run";
  opts.quiet = true;
  const TrainResult r = train_model(cfg, opts);
  EXPECT_EQ(r.steps, 800);
  return r;
}

TEST(Trainer, TinyModelOverfitsAHandfulOfRooms) {
  runtime_init({1, 1, false});  // one thread: the same numbers on every run
  const fs::path data = make_dataset("overfit", 6);
  fs::path out_dir;
  const TrainResult r = train_overfit(overfit_config(data), data, out_dir);
  // Validation NLL per token starts near 4.5 nats (uniform bins and classes) and was
  // 2.15 after 800 steps when this test was written (threshold with a margin).
  EXPECT_LT(r.best_val_nll, 2.6) << "val NLL " << r.best_val_nll;
  EXPECT_TRUE(fs::exists(out_dir / "best.pt"));
  EXPECT_TRUE(fs::exists(out_dir / "train_curves.png"));
  EXPECT_TRUE(fs::exists(out_dir / "train_log.jsonl"));
  const LoadedModel m = load_checkpoint(out_dir / "best.pt", torch::kCPU);
  EXPECT_EQ(m.meta.room_type, "bedroom");
  EXPECT_EQ(m.meta.object_types, room_type("bedroom").object_types);
  fs::remove_all(data.parent_path());
}

// Trains the tiny model with the occupancy input, the spatial translation head and
// `overrides`: the loss falls as far, and the checkpoint alone samples (tx and tz drawn
// over the cells). Returns the checkpoint.
LoadedModel overfit_with_the_grid(const std::string& name,
                                  const std::vector<std::string>& overrides) {
  runtime_init({1, 1, false});
  const fs::path data = make_dataset(name, 6);
  TrainConfig cfg = overfit_config(data);
  cfg.apply_override("network.occupancy=true");
  cfg.apply_override("network.translation_grid=8");
  for (const auto& o : overrides) cfg.apply_override(o);
  fs::path out_dir;
  const TrainResult r = train_overfit(cfg, data, out_dir);
  EXPECT_LT(r.best_val_nll, 2.6) << "val NLL " << r.best_val_nll;
  LoadedModel m = load_checkpoint(out_dir / "best.pt", torch::kCPU);
  EXPECT_EQ(m.meta.config.translation_grid, 8);
  EXPECT_EQ(m.meta.config.occupancy_frame.size(), 11u);
  Sampler sampler(m, torch::kCPU);
  SampleRequest req;
  req.floor = FloorPlan::from_points({{-2.0, -1.8}, {2.0, -1.8}, {2.0, 1.8}, {-2.0, 1.8}});
  req.n_objects = 3;
  SamplingConfig sc;
  sc.seed = 3;
  sc.max_retries = 0;
  const auto layouts = sampler.sample({req, req}, sc);
  EXPECT_EQ(layouts.size(), 2u);
  for (const auto& l : layouts) {
    EXPECT_EQ(l.objects.size(), 3u);
    for (const auto& o : l.objects)
      EXPECT_TRUE(std::isfinite(o.position.x) && std::isfinite(o.position.z));
  }
  fs::remove_all(data.parent_path());
  return m;
}

// The trainer writes the raster's frame into the model config.
TEST(Trainer, TinyModelWithTheTranslationGridOverfitsAndSamples) {
  const LoadedModel m = overfit_with_the_grid("overfit_grid", {});
  EXPECT_FALSE(m.meta.config.translation_fit);
}

// The class footprint fit in the paper's order: the trainer writes each class's small
// footprint into the model config (a double bed's larger than a nightstand's).
TEST(Trainer, TinyModelWithTheClassFootprintFitOverfitsAndSamples) {
  const LoadedModel m = overfit_with_the_grid(
      "overfit_class_fit",
      {"network.translation_fit=true", "network.translation_fit_footprint=class"});
  const auto& c = m.meta.config;
  EXPECT_EQ(c.attribute_order, "translation,size,angle");
  ASSERT_EQ(c.class_footprints.size(), 2 * static_cast<size_t>(c.n_classes));
  const auto& types = m.meta.object_types;
  auto index = [&](const std::string& label) {
    return static_cast<size_t>(std::find(types.begin(), types.end(), label) - types.begin());
  };
  const size_t bed = index("double_bed"), stand = index("nightstand");
  ASSERT_LT(bed, types.size());
  ASSERT_LT(stand, types.size());
  EXPECT_GT(c.class_footprints[2 * bed] * c.class_footprints[2 * bed + 1],
            2.0 * c.class_footprints[2 * stand] * c.class_footprints[2 * stand + 1]);
  // ... and marks the ceiling lamps as off the floor (left out of the term), not the bed.
  ASSERT_EQ(c.class_overhead.size(), static_cast<size_t>(c.n_classes));
  EXPECT_EQ(c.class_overhead[bed], 0);
  const size_t lamp = index("pendant_lamp");
  ASSERT_LT(lamp, types.size());
  EXPECT_EQ(c.class_overhead[lamp], 1);
}

}  // namespace
}  // namespace cofs
