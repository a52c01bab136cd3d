// Checkpoints: a round trip keeps every tensor and the metadata; corrupt, truncated,
// foreign and incompatible files are InputErrors naming the file.
#include <gtest/gtest.h>

#include <torch/torch.h>
#include <unistd.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "core/error.h"
#include "core/file_io.h"
#include "layout/room_type.h"
#include "model/checkpoint.h"
#include "model/tokenizer.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;

ModelMeta tiny_meta() {
  ModelMeta m;
  m.config.n_classes = 21;
  m.config.max_objects = 5;
  m.config.d_model = 32;
  m.config.value_encoding_dims = 32;
  m.config.d_ff = 64;
  m.config.n_encoder_layers = 1;
  m.config.n_decoder_layers = 1;
  m.config.head_hidden = 16;
  m.config.head_hidden2 = 16;
  m.config.resnet_width = 4;
  m.room_type = "bedroom";
  m.object_types = room_type("bedroom").object_types;
  m.bounds.lo = {-3, 0, -3, 0.1f, 0.1f, 0.1f, -3.14f};
  m.bounds.hi = {3, 3, 3, 1.5f, 1.5f, 1.5f, 3.14f};
  m.object_counts = {0, 0, 0, 4, 3, 1};
  m.command = "cofs train --test";
  return m;
}

fs::path tmp(const std::string& name) {
  return fs::temp_directory_path() /
         ("cofs_ckpt_" + name + "_" + std::to_string(::getpid()) + ".pt");
}

TEST(Checkpoint, RoundTripKeepsTensorsAndMeta) {
  torch::manual_seed(0);
  const ModelMeta meta = tiny_meta();
  CofsModel model(meta.config);
  const fs::path p = tmp("roundtrip");
  save_checkpoint(p, model, meta);
  const LoadedModel back = load_checkpoint(p, torch::kCPU);
  EXPECT_EQ(back.meta.to_json(), meta.to_json());
  auto orig = model->named_parameters();
  for (const auto& q : back.model->named_parameters()) {
    EXPECT_TRUE(torch::equal(q.value(), *orig.find(q.key()))) << q.key();
  }
  // fp16 storage loads into float32 tensors within half precision.
  save_checkpoint(p, model, meta, nullptr, /*half=*/true);
  const LoadedModel h = load_checkpoint(p, torch::kCPU);
  for (const auto& q : h.model->named_parameters()) {
    EXPECT_EQ(q.value().dtype(), torch::kFloat);
    EXPECT_TRUE(torch::allclose(q.value(), *orig.find(q.key()), 1e-2, 1e-3)) << q.key();
  }
  // A network with the object summary keeps it (and its weights) through the file.
  ModelMeta with_summary = meta;
  with_summary.config.object_summary = true;
  CofsModel summarised(with_summary.config);
  {
    torch::NoGradGuard no_grad;
    summarised->object_summary->weight.normal_();
  }
  save_checkpoint(p, summarised, with_summary);
  const LoadedModel s = load_checkpoint(p, torch::kCPU);
  ASSERT_TRUE(s.model->config().object_summary);
  EXPECT_TRUE(torch::equal(s.model->object_summary->weight, summarised->object_summary->weight));
  fs::remove(p);
}

TEST(Checkpoint, BadFilesAreClearErrors) {
  const ModelMeta meta = tiny_meta();
  CofsModel model(meta.config);
  const fs::path p = tmp("bad");
  save_checkpoint(p, model, meta);
  const std::string bytes = read_file(p);
  auto expect_error = [&](const std::string& content, const std::string& needle) {
    write_file_atomic(p, content);
    try {
      load_checkpoint(p, torch::kCPU);
      ADD_FAILURE() << "no error for " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error(bytes.substr(0, bytes.size() / 2), "not a readable cofs checkpoint");  // truncated
  expect_error("garbage that is not a zip archive", "not a readable cofs checkpoint");
  std::string flipped = bytes;
  for (size_t i = 200; i < flipped.size(); i += 97)
    flipped[i] = static_cast<char>(flipped[i] ^ 0x5a);
  write_file_atomic(p, flipped);
  EXPECT_THROW(load_checkpoint(p, torch::kCPU), InputError);
  // A torch archive without our metadata.
  {
    torch::serialize::OutputArchive ar;
    ar.write("x", torch::ones({2}));
    ar.save_to(p.string());
  }
  EXPECT_THROW(load_checkpoint(p, torch::kCPU), InputError);
  EXPECT_THROW(load_checkpoint(tmp("missing"), torch::kCPU), InputError);
  fs::remove(p);
}

// The message of the InputError that loading `p` raises ("" when it loads).
std::string load_error(const fs::path& p) {
  try {
    load_checkpoint(p, torch::kCPU);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

fs::path shipped(const std::string& room) {
  return fs::path(COFS_SOURCE_DIR) / "models" / (room + ".pt");
}

// Issue 13: LibTorch's zip reader skips CRCs, so 4 KB overwritten in the middle of
// models/bedroom.pt, or one flipped bit, loaded silently and changed the layouts.
TEST(Checkpoint, OverwrittenBlockOrFlippedBitIsAnError) {
  const std::string bytes = read_file(shipped("bedroom"));
  const fs::path p = tmp("corrupt");
  std::string b = bytes;
  std::mt19937 rng(13);
  for (size_t i = b.size() / 2; i < b.size() / 2 + 4096; ++i) b[i] = static_cast<char>(rng());
  write_file_atomic(p, b);
  std::string what = load_error(p);
  EXPECT_NE(what.find(p.string() + ": not a readable cofs checkpoint: archive/data/"),
            std::string::npos)
      << what;
  EXPECT_NE(what.find("CRC-32 mismatch"), std::string::npos) << what;
  for (const size_t at : {bytes.size() / 2, bytes.size() / 3, size_t{300}}) {
    b = bytes;
    b[at] = static_cast<char>(b[at] ^ 0x10);
    write_file_atomic(p, b);
    what = load_error(p);
    EXPECT_NE(what.find(p.string() + ": not a readable cofs checkpoint"), std::string::npos)
        << at << ": " << what;
  }
  fs::remove(p);
}

// Checkpoints written before the check (the shipped ones) load unchanged.
TEST(Checkpoint, ShippedModelsStillLoad) {
  for (const char* room : {"bedroom", "livingroom", "diningroom", "library"}) {
    EXPECT_EQ(load_error(shipped(room)), "") << room;
  }
}

// NaN weights gave a 44-line torch stack trace at sampling; now one line at loading.
TEST(Checkpoint, NonFiniteWeightsAreAOneLineError) {
  const ModelMeta meta = tiny_meta();
  CofsModel model(meta.config);
  std::string name;
  {
    torch::NoGradGuard no_grad;
    auto params = model->named_parameters();
    name = params.begin()->key();
    params.begin()->value().view(-1)[0] = std::numeric_limits<float>::quiet_NaN();
    params.begin()->value().view(-1)[1] = std::numeric_limits<float>::infinity();
  }
  const fs::path p = tmp("nan");
  for (const bool half : {false, true}) {
    save_checkpoint(p, model, meta, nullptr, half);
    const std::string what = load_error(p);
    EXPECT_EQ(what, p.string() + ": tensor '" + name + "' holds 1 NaN and 1 infinite values (of " +
                        std::to_string(model->named_parameters().begin()->value().numel()) +
                        "): a corrupt checkpoint or a diverged training run");
    EXPECT_EQ(what.find('\n'), std::string::npos);
  }
  fs::remove(p);
}

TEST(Checkpoint, NonFiniteOptimizerStateIsAnErrorOnResume) {
  const ModelMeta meta = tiny_meta();
  CofsModel model(meta.config);
  torch::optim::AdamW opt(model->parameters(), torch::optim::AdamWOptions(1e-3));
  for (auto& p : model->parameters()) p.mutable_grad() = torch::ones_like(p);
  opt.step();  // creates the moments
  const fs::path p = tmp("nan_opt");
  save_checkpoint(p, model, meta, &opt);
  torch::optim::AdamW fresh(model->parameters(), torch::optim::AdamWOptions(1e-3));
  EXPECT_TRUE(load_optimizer_state(p, fresh));  // finite: loads
  {
    torch::NoGradGuard ng;
    auto& st = static_cast<torch::optim::AdamWParamState&>(*opt.state().begin()->second);
    st.exp_avg_sq().view(-1)[0] = std::numeric_limits<float>::quiet_NaN();
  }
  save_checkpoint(p, model, meta, &opt);
  torch::optim::AdamW again(model->parameters(), torch::optim::AdamWOptions(1e-3));
  try {
    load_optimizer_state(p, again);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              p.string() +
                  ": optimizer state holds 1 NaN or infinite values: a corrupt "
                  "checkpoint or a diverged training run");
  }
  fs::remove(p);
}

TEST(Checkpoint, IncompatibleMetaIsAClearError) {
  ModelMeta meta = tiny_meta();
  std::string j = meta.to_json();
  EXPECT_THROW(ModelMeta::from_json(
                   j.replace(j.find("\"format_version\":1"), 18, "\"format_version\":9"), "x.pt"),
               InputError);
  meta.object_types.pop_back();  // 20 names for a 21-class model
  EXPECT_THROW(ModelMeta::from_json(meta.to_json(), "x.pt"), InputError);
}

// The sampling defaults recorded with a model (ModelMeta::guard_chairs): kept through the
// JSON, off for a checkpoint written before they existed, and a wrong type is an error.
TEST(Checkpoint, SamplingDefaultsTravelInTheMeta) {
  ModelMeta meta = tiny_meta();
  EXPECT_FALSE(meta.guard_chairs);
  meta.guard_chairs = true;
  EXPECT_TRUE(ModelMeta::from_json(meta.to_json(), "x.pt").guard_chairs);
  nlohmann::json j = nlohmann::json::parse(meta.to_json());
  j.erase("sampling_defaults");  // a checkpoint of before session 22
  EXPECT_FALSE(ModelMeta::from_json(j.dump(), "x.pt").guard_chairs);
  j["sampling_defaults"] = {{"guard_chairs", "yes"}};
  EXPECT_THROW(ModelMeta::from_json(j.dump(), "x.pt"), InputError);
  j["sampling_defaults"] = 3;
  try {
    ModelMeta::from_json(j.dump(), "x.pt");
    ADD_FAILURE() << "sampling_defaults 3 was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sampling_defaults"), std::string::npos) << e.what();
  }
}

TEST(TokenizerTest, EncodeDecodeRoundTripAndRotation) {
  const ModelMeta meta = tiny_meta();
  const Tokenizer tok{meta.object_types, meta.bounds, 3.1f, 64};
  Layout l;
  l.room_type = "bedroom";
  l.floor = FloorPlan::from_points({{-2, -2}, {2, -2}, {2, 2}, {-2, 2}});
  Object o;
  o.label = "wardrobe";
  o.position = {1.0f, 1.0f, -1.5f};
  o.half_size = {0.6f, 1.0f, 0.3f};
  o.yaw = 0.5f;
  l.objects = {o};
  const RoomTokens t = tok.encode(l, 0.0, {});
  ASSERT_EQ(t.cls.size(), 1u);
  EXPECT_EQ(t.cls[0], room_type("bedroom").class_index("wardrobe"));
  EXPECT_EQ(t.floor.size(), 64u * 64u);
  const Object back = tok.decode_object(t.cls[0], t.val.data());
  EXPECT_NEAR(back.position.x, 1.0f, 1e-5);
  EXPECT_NEAR(back.half_size.z, 0.3f, 1e-5);
  EXPECT_NEAR(back.yaw, 0.5f, 1e-5);
  // A quarter turn maps (x, z) -> (z, -x) and adds pi/2 to the yaw.
  const RoomTokens r = tok.encode(l, M_PI / 2, {});
  const Object rot = tok.decode_object(r.cls[0], r.val.data());
  EXPECT_NEAR(rot.position.x, -1.5f, 1e-4);
  EXPECT_NEAR(rot.position.z, -1.0f, 1e-4);
  EXPECT_NEAR(rot.yaw, 0.5f + M_PI / 2, 1e-4);
  Object bad = o;
  bad.label = "piano";
  l.objects = {bad};
  EXPECT_THROW(tok.encode(l, 0.0, {}), InputError);
}

TEST(TokenizerTest, RotationSafeBoundsContainEveryRotation) {
  AttrBounds b;
  b.lo = {-2, 0, -3, 0.1f, 0.1f, 0.1f, -1};
  b.hi = {2.5f, 3, 1, 1, 1, 1, 1};
  const AttrBounds any = rotation_safe_bounds(b);
  const AttrBounds quarter = rotation_safe_bounds(b, true);
  EXPECT_FLOAT_EQ(quarter.hi[kTx], 3.0f);
  EXPECT_FLOAT_EQ(quarter.lo[kTz], -3.0f);
  EXPECT_NEAR(any.hi[kTx], std::sqrt(2.5 * 2.5 + 3.0 * 3.0), 1e-5);
  EXPECT_NEAR(any.hi[kYaw], M_PI, 1e-6);
}

}  // namespace
}  // namespace cofs
