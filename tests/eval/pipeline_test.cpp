// `cofs evaluate`'s pipeline end to end on a tiny dataset (synth rooms written with
// write_dataset) and a tiny untrained model (save_checkpoint), with a TorchScript
// feature network made here (not Inception), two refresh modes side by side.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/file_io.h"
#include "data/dataset.h"
#include "eval/evaluate.h"
#include "eval_test_util.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "synth/synth.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;

struct Fixture {
  test::TempDir dir;
  fs::path data, model, feat;
  Fixture() {
    const RoomType& rt = room_type("bedroom");
    data = dir.path() / "data";
    write_dataset(data, synth_rooms(rt, 11, 16), rt.name, {0.5, 0.2}, 3, false);
    const Dataset ds = Dataset::open(data);
    ModelMeta meta;
    meta.config.n_classes = ds.stats().n_object_types();
    meta.config.max_objects = rt.max_objects;
    meta.config.d_model = 32;
    meta.config.value_encoding_dims = 32;
    meta.config.d_ff = 64;
    meta.config.n_encoder_layers = 1;
    meta.config.n_decoder_layers = 1;
    meta.config.head_hidden = 32;
    meta.config.head_hidden2 = 16;
    meta.config.resnet_width = 8;
    meta.config.mask_size = 32;
    meta.config.n_mixtures = 2;
    meta.room_type = rt.name;
    meta.object_types = ds.stats().object_types;
    meta.bounds = ds.stats().bounds();
    meta.room_side = rt.room_side;
    meta.object_counts.assign(static_cast<size_t>(rt.max_objects) + 1, 1);
    torch::manual_seed(5);
    CofsModel net(meta.config);
    model = dir.path() / "tiny.pt";
    save_checkpoint(model, net, meta);
    feat = dir.path() / "feat.pt";
    test::save_mean_feature_net(feat, 3);
  }
  EvalOptions options(const std::string& out) const {
    EvalOptions o;
    o.models = {model};
    o.data = data;
    o.out = dir.path() / out;
    o.batch_size = 2;
    o.fid_repeats = 2;
    o.kid_subsets = 2;
    o.timing_rooms = 1;
    o.grid_rooms = 2;
    o.quiet = true;
    o.cas_options.epochs = 1;
    o.cas_options.repeats = 2;
    o.cas_options.image_size = 64;
    o.cas_options.batch_size = 8;
    return o;
  }
};

TEST(Pipeline, EndToEndWithCustomFeaturesAndTwoRefreshModes) {
  Fixture fx;
  EvalOptions o = fx.options("report");
  o.feature_net = fx.feat;
  o.refresh_modes = {Refresh::kToken, Refresh::kOnce};
  const EvalSummary s = run_evaluation(o);
  for (const char* f : {"report.md", "report.json", "class_histograms.png", "renders_grid.png",
                        "attribute_histograms.png"}) {
    EXPECT_TRUE(fs::exists(o.out / f)) << f;
  }
  const auto j = nlohmann::json::parse(read_file(o.out / "report.json"));
  EXPECT_EQ(j.dump(2) + "\n", s.report_json);
  const int n = j["dataset"]["rooms_evaluated"];
  EXPECT_GE(n, 2);
  ASSERT_EQ(j["systems"].size(), 2u);
  EXPECT_FALSE(j["protocol"]["features_are_inception"].get<bool>());
  for (const auto& sys : j["systems"]) {
    EXPECT_TRUE(std::isfinite(sys["kl_x1e3"].get<double>()));
    EXPECT_GE(sys["kl_x1e3"].get<double>(), 0.0);
    EXPECT_EQ(sys["fid"]["values"].size(), 2u);
    EXPECT_EQ(sys["kid"]["values"].size(), 2u);
    EXPECT_EQ(sys["cas"]["values"].size(), 2u);
    EXPECT_FALSE(sys["cas"]["pretrained"].get<bool>());
    EXPECT_EQ(sys["cas"]["meaningful"], j["cas_sanity"]["passed"]);  // flagged by the sanity check
    EXPECT_GT(sys["nll"]["per_token"].get<double>(), 0.0);
    EXPECT_GT(sys["parameters"].get<int64_t>(), 0);
    EXPECT_GT(sys["time"]["batch1_ms_per_layout"].get<double>(), 0.0);
    EXPECT_EQ(sys["physical"]["scenes"].get<int>(), n);
    EXPECT_EQ(sys["rules"]["layouts"].get<int>(), n);
    // The ground-truth object count is kept.
    EXPECT_EQ(sys["objects"], j["ground_truth"]["objects"]);
    // The plausibility by class adds up to the totals.
    int64_t objects = 0, colliding = 0, pairs = 0;
    for (const auto& [label, c] : sys["physical"]["by_class"].items()) {
      objects += c["objects"].get<int64_t>();
      colliding += c["colliding"].get<int64_t>();
    }
    for (const auto& [names, count] : sys["physical"]["colliding_class_pairs"].items())
      pairs += count.get<int64_t>();
    int64_t later = 0;
    for (const auto& [label, count] : sys["physical"]["colliding_pairs_by_later_class"].items())
      later += count.get<int64_t>();
    EXPECT_EQ(later, sys["physical"]["colliding_pairs"].get<int64_t>());
    EXPECT_EQ(objects, sys["physical"]["objects"].get<int64_t>());
    EXPECT_EQ(colliding, sys["physical"]["colliding_objects"].get<int64_t>());
    EXPECT_EQ(pairs, sys["physical"]["colliding_pairs"].get<int64_t>());
  }
  // The CAS sanity check ran once, with the CAS options (1 epoch: whatever it gives).
  ASSERT_TRUE(j["cas_sanity"].is_object());
  EXPECT_EQ(j["cas_sanity"]["values"].size(), 2u);
  EXPECT_TRUE(j["cas_sanity"]["passed"].is_boolean());
  EXPECT_GT(j["cas_sanity"]["last_epoch_loss"].get<double>(), 0.0);
  EXPECT_EQ(j["systems"][0]["refresh"], "token");
  EXPECT_EQ(j["systems"][1]["refresh"], "once");
  // Same model: the teacher-forced NLL is shared.
  EXPECT_EQ(j["systems"][0]["nll"], j["systems"][1]["nll"]);
  EXPECT_DOUBLE_EQ(j["ground_truth"]["rules"]["pass_rate"].get<double>(), 1.0);
  // The KL sampling floor: 20 draws of as many real rooms of the other splits.
  const auto& floor = j["ground_truth"]["kl_x1e3_sampling_floor"];
  ASSERT_TRUE(floor.is_object());
  EXPECT_EQ(floor["values"].size(), 20u);
  EXPECT_GT(floor["mean"].get<double>(), 0.0);
  EXPECT_EQ(floor["drawn_rooms"].get<int>(), n);
  EXPECT_EQ(floor["pool_splits"], nlohmann::json({"train", "val"}));
  const std::string md = read_file(o.out / "report.md");
  EXPECT_NE(md.find("the sampling floor"), std::string::npos);
  EXPECT_NE(md.find("NOT Inception"), std::string::npos);
  EXPECT_NE(md.find("trained from scratch"), std::string::npos);
  EXPECT_NE(md.find("tiny.pt / once"), std::string::npos);
  EXPECT_NE(md.find("CAS sanity"), std::string::npos);
  EXPECT_NE(md.find("## Plausibility by class: tiny.pt / token"), std::string::npos);
  EXPECT_NE(md.find("## Plausibility by class: tiny.pt / once"), std::string::npos);

  // The folder exists now: without overwrite it is an error, with it a replacement.
  EXPECT_THROW(run_evaluation(o), InputError);
}

// Two shards and their merge give the unsharded report: the same layouts (generation
// batch b is seeded by b alone), metrics and NLL; a merge refuses missing, repeated or
// foreign shards.
TEST(Pipeline, ShardsMergeIntoTheUnshardedReport) {
  Fixture fx;
  auto opts = [&](const std::string& out) {
    EvalOptions o = fx.options(out);
    o.feature_net = fx.feat;
    o.cas = false;
    o.refresh_modes = {Refresh::kOnce};
    o.sampling.max_retries = 4;  // the guard's counts are summed over the shards too
    return o;
  };
  const EvalOptions whole = opts("whole");
  run_evaluation(whole);
  for (int i = 0; i < 2; ++i) {
    EvalOptions o = opts("shard" + std::to_string(i));
    o.shard = parse_shard(std::to_string(i) + "/2");
    run_evaluation(o);
    EXPECT_TRUE(fs::exists(o.out / "shard.json"));
    EXPECT_FALSE(fs::exists(o.out / "report.json"));
  }
  EvalOptions m = opts("merged");
  m.merge = {fx.dir.path() / "shard1", fx.dir.path() / "shard0"};
  run_evaluation(m);
  const auto a = nlohmann::json::parse(read_file(whole.out / "report.json"));
  const auto b = nlohmann::json::parse(read_file(m.out / "report.json"));
  const auto& sa = a["systems"][0];
  const auto& sb = b["systems"][0];
  for (const char* k :
       {"class_histogram", "kl", "physical", "rules", "fid", "kid", "objects", "guard"}) {
    EXPECT_EQ(sa[k], sb[k]) << k;
  }
  EXPECT_NEAR(sa["nll"]["per_token"].get<double>(), sb["nll"]["per_token"].get<double>(), 1e-9);
  EXPECT_EQ(sa["nll"]["tokens"], sb["nll"]["tokens"]);
  EXPECT_EQ(b["merged_shards"], 2);
  EXPECT_GT(sb["guard"]["objects"].get<int64_t>(), 0);
  EXPECT_GT(sb["guard"]["resampled"].get<int64_t>(), 0);  // an untrained model's draws fail
  EXPECT_EQ(sb["guard"]["max_retries"], 4);

  auto merge_error = [&](std::vector<fs::path> dirs, EvalOptions o) {
    o.out = fx.dir.path() / "bad-merge";
    o.merge = std::move(dirs);
    try {
      run_evaluation(o);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(merge_error({fx.dir.path() / "shard0"}, opts("x"))
                .find("need shards 0..1 of 2 once each, got 0"),
            std::string::npos);
  EXPECT_NE(merge_error({fx.dir.path() / "shard0", fx.dir.path() / "shard0"}, opts("x"))
                .find("once each"),
            std::string::npos);
  EvalOptions other_seed = opts("x");
  other_seed.seed = 7;
  EXPECT_NE(merge_error({fx.dir.path() / "shard0", fx.dir.path() / "shard1"}, other_seed)
                .find("other options"),
            std::string::npos);
  EvalOptions other_snap = opts("x");  // the guard's yaw snap is part of the options too
  other_snap.sampling.snap_yaw_deg = 2.0;
  EXPECT_NE(merge_error({fx.dir.path() / "shard0", fx.dir.path() / "shard1"}, other_snap)
                .find("other options"),
            std::string::npos);
  EXPECT_NE(merge_error({fx.dir.path() / "whole"}, opts("x")).find("not a shard folder"),
            std::string::npos);
  EvalOptions both = opts("x");
  both.shard = parse_shard("0/2");
  both.merge = {fx.dir.path() / "shard0"};
  EXPECT_THROW(run_evaluation(both), InputError);
}

TEST(Pipeline, WithoutInceptionFidIsSkippedNotFaked) {
  Fixture fx;
  EvalOptions o = fx.options("plain");
  o.cas = false;
  o.max_rooms = 3;
  const EvalSummary s = run_evaluation(o);
  const auto j = nlohmann::json::parse(s.report_json);
  EXPECT_LE(j["dataset"]["rooms_evaluated"].get<int>(), 3);
  EXPECT_TRUE(j["systems"][0]["fid"].is_null());
  EXPECT_TRUE(j["systems"][0]["cas"].is_null());
  EXPECT_TRUE(j["cas_sanity"].is_null());
  EXPECT_NE(j["protocol"]["fid_skipped"].get<std::string>().find("inception-2015-12-05.pt"),
            std::string::npos);
  const std::string md = read_file(o.out / "report.md");
  EXPECT_NE(md.find("FID/KID not computed"), std::string::npos);
  o.overwrite = true;
  o.nll = false;
  EXPECT_NO_THROW(run_evaluation(o));
}

TEST(Pipeline, BadInputsAreInputErrors) {
  Fixture fx;
  EvalOptions o = fx.options("bad");
  o.models = {fx.dir.path() / "missing.pt"};
  EXPECT_THROW(run_evaluation(o), InputError);
  o = fx.options("bad");
  o.data = fx.dir.path() / "nodata";
  EXPECT_THROW(run_evaluation(o), InputError);
  o = fx.options("bad");
  o.inception = fx.feat;  // no `layers` submodule
  EXPECT_THROW(run_evaluation(o), InputError);
  o = fx.options("bad");
  o.batch_size = 0;
  EXPECT_THROW(run_evaluation(o), InputError);
  o = fx.options("bad");
  o.split = "nosuchsplit";
  EXPECT_THROW(run_evaluation(o), InputError);
  EXPECT_FALSE(fs::exists(fx.dir.path() / "bad"));
}

}  // namespace
}  // namespace cofs
