// Slow training test: a tiny model overfits a handful of synthetic rooms.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "runtime/runtime.h"
#include "train/train_fixtures.h"
#include "train/trainer.h"

namespace cofs {
namespace {

using namespace test;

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

}  // namespace
}  // namespace cofs
