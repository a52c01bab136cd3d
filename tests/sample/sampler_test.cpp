// The sampler with a tiny untrained model (properties that hold whatever the model's
// quality): fixed values of random condition files appear exactly, seeded runs repeat
// byte for byte, completion keeps the given objects, the paper's class-token example,
// values in range over 1000 batched samples, likelihood queries, and bad input as
// InputErrors with clear messages. --max-retries is checked with the shipped model.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <random>

#include "core/constants.h"
#include "core/error.h"
#include "layout/condition.h"
#include "layout/geometry.h"
#include "layout/plausibility.h"
#include "layout/room_type.h"
#include "layout/scene_json.h"
#include "sample/sampler.h"
#include "sample_test_util.h"
#include "synth/rules.h"
#include "test_util.h"

namespace cofs {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using test::expect_input_error;

class SamplerTest : public ::testing::Test {
 protected:
  LoadedModel model = test::tiny_model();
  Sampler sampler{model, torch::kCPU};
  FloorPlan floor = test::test_floor();
};

// A random condition file: random n_objects (or none), random subsets of class /
// position / size (full or half) / yaw (radians or degrees) per object, values drawn
// inside the model's bounds.
std::string random_condition_json(std::mt19937_64& rng, const ModelMeta& meta) {
  auto u = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng);
  };
  auto coin = [&](double p) { return std::bernoulli_distribution(p)(rng); };
  const AttrBounds& b = meta.bounds;
  const int given = std::uniform_int_distribution<int>(0, 6)(rng);
  Json j;
  if (coin(0.5)) j["format"] = "cofs-condition";
  if (coin(0.3)) j["room_type"] = "bedroom";
  // At most 8 objects: the refresh-token sampler re-runs the encoder per token, and
  // shorter sequences keep this test at seconds.
  if (coin(0.6)) j["n_objects"] = std::uniform_int_distribution<int>(std::max(1, given), 8)(rng);
  j["objects"] = Json::array();
  for (int i = 0; i < given; ++i) {
    Json o = Json::object();
    if (coin(0.5)) {
      o["class"] = meta.object_types[std::uniform_int_distribution<size_t>(
          0, meta.object_types.size() - 1)(rng)];
    }
    if (coin(0.6)) {
      Json p = Json::array();
      for (int a = 0; a < 3; ++a)
        p.push_back(coin(0.6) ? Json(u(b.lo[a], b.hi[a])) : Json(nullptr));
      o["position"] = p;
    }
    if (coin(0.5)) {
      const bool full = coin(0.5);
      Json s = Json::object();
      for (int a = 0; a < 3; ++a) {
        if (!coin(0.6)) continue;
        const double half = u(b.lo[3 + a], b.hi[3 + a]);
        s[std::string(1, "xyz"[a])] = full ? 2 * half : half;
      }
      o[full ? "size" : "half_size"] = s;
    }
    if (coin(0.4)) {
      if (coin(0.5)) {
        o["yaw"] = u(-3.14, 3.14);
      } else {
        o["yaw_deg"] = u(-179.9, 179.9);
      }
    }
    j["objects"].push_back(o);
  }
  return j.dump();
}

TEST_F(SamplerTest, FixedValuesOfRandomConditionFilesAppearExactly) {
  std::mt19937_64 rng(2024);
  std::vector<SampleRequest> reqs;
  for (int i = 0; i < 200; ++i) {
    SampleRequest r;
    r.floor = floor;
    r.condition =
        condition_from_json(random_condition_json(rng, model.meta), "random " + std::to_string(i));
    if (r.condition.n_objects == 0)
      r.n_objects = std::max<int>(1, static_cast<int>(r.condition.objects.size()));
    reqs.push_back(std::move(r));
  }
  SamplingConfig cfg;
  cfg.seed = 11;
  const auto layouts = sampler.sample(reqs, cfg);
  ASSERT_EQ(layouts.size(), reqs.size());
  int checked = 0, violations = 0;
  for (size_t i = 0; i < reqs.size(); ++i) {
    const LayoutCondition& c = reqs[i].condition;
    const Layout& l = layouts[i];
    ASSERT_GE(l.objects.size(), c.objects.size());
    if (c.n_objects > 0) {
      EXPECT_EQ(static_cast<int>(l.objects.size()), c.n_objects) << "request " << i;
    }
    for (size_t j = 0; j < c.objects.size(); ++j) {
      const ObjectCondition& oc = c.objects[j];
      const Object& o = l.objects[j];
      if (oc.label) {
        ++checked;
        violations += o.label != *oc.label;
      }
      const auto v = attr_values(o);
      for (size_t a = 0; a < 7; ++a) {
        if (!oc.values[a]) continue;
        ++checked;
        if (v[a] != *oc.values[a]) {
          ++violations;
          ADD_FAILURE() << "request " << i << " object " << j << " attribute " << a << ": " << v[a]
                        << " != " << *oc.values[a];
        }
      }
    }
  }
  EXPECT_GT(checked, 300);
  EXPECT_EQ(violations, 0) << "of " << checked << " fixed values";
}

TEST_F(SamplerTest, SameSeedSameBytesDifferentSeedDifferentLayouts) {
  std::vector<SampleRequest> reqs(3);
  for (auto& r : reqs) r.floor = floor;
  reqs[1].condition.objects.push_back(ObjectCondition{});
  reqs[1].condition.objects.back().label = "double_bed";
  SamplingConfig cfg;
  cfg.seed = 5;
  const auto a = sampler.sample(reqs, cfg);
  const auto b = sampler.sample(reqs, cfg);
  cfg.seed = 6;
  const auto c = sampler.sample(reqs, cfg);
  int differ = 0;
  for (size_t i = 0; i < reqs.size(); ++i) {
    EXPECT_EQ(scene_to_json(a[i]), scene_to_json(b[i])) << "layout " << i;
    differ += scene_to_json(a[i]) != scene_to_json(c[i]);
  }
  EXPECT_EQ(differ, 3);
  for (Refresh r : {Refresh::kObject, Refresh::kOnce}) {
    cfg.refresh = r;
    EXPECT_EQ(scene_to_json(sampler.sample(reqs, cfg)[0]),
              scene_to_json(sampler.sample(reqs, cfg)[0]))
        << refresh_name(r);
  }
}

TEST_F(SamplerTest, CompletionKeepsTheGivenObjectsExactly) {
  std::vector<Object> given = {
      {"double_bed", {0.1f, 0.45f, -1.2f}, {0.9f, 0.45f, 0.95f}, 0.0f},
      {"nightstand", {-1.23456f, 0.27f, -1.9f}, {0.25f, 0.27f, 0.21f}, 0.001f},
      {"wardrobe", {2.1f, 1.1f, 0.75f}, {0.9f, 0.99f, 0.3f}, -1.5707964f},
      {"ceiling_lamp", {0.3f, 2.62f, 0.8f}, {0.3f, 0.08f, 0.3f}, 3.1415f},
  };
  SampleRequest r;
  r.floor = floor;
  for (const auto& o : given) r.condition.objects.push_back(ObjectCondition::from_object(o));
  r.n_objects = 7;
  SamplingConfig cfg;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    cfg.seed = seed;
    cfg.max_retries = seed == 4 ? 3 : 0;
    cfg.drop_unresolved = false;  // the untrained model's objects are kept: 7 of them
    const auto l = sampler.sample({r, r}, cfg);
    for (const auto& layout : l) {
      ASSERT_EQ(layout.objects.size(), 7u);
      for (size_t j = 0; j < given.size(); ++j) {
        const Object& o = layout.objects[j];
        EXPECT_EQ(o.label, given[j].label);
        EXPECT_EQ(attr_values(o), attr_values(given[j])) << "object " << j << " seed " << seed;
      }
    }
  }
}

TEST_F(SamplerTest, PaperExampleClassTokensFixed) {
  const LayoutCondition c =
      read_condition_json(fs::path(COFS_SOURCE_DIR) / "examples" / "condition_paper_classes.json");
  ASSERT_EQ(c.objects.size(), 4u);
  const std::vector<std::string> want = {"ceiling_lamp", "double_bed", "wardrobe", "table"};
  std::vector<SampleRequest> reqs(20);
  for (auto& r : reqs) {
    r.floor = floor;
    r.condition = c;
  }
  const auto layouts = sampler.sample(reqs, SamplingConfig{});
  for (const auto& l : layouts) {
    ASSERT_GE(l.objects.size(), 4u);
    for (size_t j = 0; j < 4; ++j) EXPECT_EQ(l.objects[j].label, want[j]);
  }
}

TEST_F(SamplerTest, EveryShippedConditionExampleSamples) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(fs::path(COFS_SOURCE_DIR) / "examples")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("condition_", 0) != 0 || e.path().extension() != ".json") continue;
    ++n;
    SampleRequest r;
    r.floor = floor;
    r.condition = read_condition_json(e.path());
    const auto l = sampler.sample({r}, SamplingConfig{});
    ASSERT_EQ(l.size(), 1u) << name;
    EXPECT_GE(l[0].objects.size(), r.condition.objects.size()) << name;
  }
  EXPECT_GE(n, 3);
}

TEST_F(SamplerTest, ThousandBatchedSamplesAreFiniteAndInRange) {
  std::vector<SampleRequest> reqs(1000);
  std::mt19937_64 rng(3);
  for (auto& r : reqs) {
    r.floor = floor;
    r.n_objects = std::uniform_int_distribution<int>(1, 4)(rng);  // short sequences keep this fast
  }
  SamplingConfig cfg;
  cfg.seed = 9;
  cfg.refresh = Refresh::kOnce;  // the value ranges do not depend on the refresh mode
  cfg.temperature = 1.5;         // a wide distribution reaches the edges of the bounds
  SampleStats st;
  const auto layouts = sampler.sample(reqs, cfg, &st);
  ASSERT_EQ(layouts.size(), 1000u);
  const AttrBounds& b = model.meta.bounds;
  int64_t objects = 0;
  for (const auto& l : layouts) {
    for (const auto& o : l.objects) {
      ++objects;
      ASSERT_NE(std::find(model.meta.object_types.begin(), model.meta.object_types.end(), o.label),
                model.meta.object_types.end());
      const auto v = attr_values(o);
      for (size_t a = 0; a < 7; ++a) {
        ASSERT_TRUE(std::isfinite(v[a])) << "attribute " << a;
        ASSERT_GE(v[a], b.lo[a] - 1e-5f) << "attribute " << a;
        ASSERT_LE(v[a], b.hi[a] + 1e-5f) << "attribute " << a;
      }
      ASSERT_GT(o.half_size.x, 0.0f);
      ASSERT_GT(o.half_size.y, 0.0f);
      ASSERT_GT(o.half_size.z, 0.0f);
      ASSERT_LE(std::abs(o.yaw), static_cast<float>(M_PI));
    }
    EXPECT_NO_THROW(validate_layout(l));
  }
  EXPECT_EQ(objects, st.objects);
  std::cout << "1000 layouts, " << objects << " objects in " << st.seconds << " s\n";
}

TEST_F(SamplerTest, LikelihoodQueriesAreFiniteAndConsistent) {
  Layout l;
  l.room_type = "bedroom";
  l.floor = floor;
  l.objects = {{"double_bed", {0.1f, 0.45f, -1.2f}, {0.9f, 0.45f, 0.95f}, 0.0f},
               {"nightstand", {-1.2f, 0.27f, -1.9f}, {0.25f, 0.27f, 0.21f}, 0.0f},
               {"wardrobe", {2.1f, 1.1f, 0.75f}, {0.9f, 0.99f, 0.3f}, -1.57f}};
  const auto all = sampler.object_scores(l);
  ASSERT_EQ(all.size(), 3u);
  const auto one = sampler.object_scores(l, {2});
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].index, 2);
  EXPECT_NEAR(one[0].log_likelihood, all[2].log_likelihood, 1e-3);
  for (const auto& s : all) {
    EXPECT_TRUE(std::isfinite(s.log_likelihood));
    EXPECT_LT(s.log_likelihood, 0.0);
  }
  const auto [nll, tokens] = sampler.layout_nll(l);
  EXPECT_EQ(tokens, 24);
  EXPECT_TRUE(std::isfinite(nll));
  EXPECT_GT(nll, 0.0);

  SampleRequest q;
  q.floor = floor;
  for (const auto& o : l.objects) q.condition.objects.push_back(ObjectCondition::from_object(o));
  q.condition.objects.push_back(ObjectCondition{});
  q.condition.objects.back().values[kTx] = 1.0f;
  q.condition.objects.back().values[kTz] = -0.5f;
  const auto probs = sampler.class_probabilities({q, q});
  ASSERT_EQ(probs.size(), 2u);
  double sum = 0;
  for (size_t i = 0; i < probs[0].size(); ++i) {
    sum += probs[0][i].probability;
    if (i > 0) {
      EXPECT_GE(probs[0][i - 1].probability, probs[0][i].probability);
    }
    EXPECT_NEAR(probs[0][i].probability, probs[1][i].probability, 1e-6);
  }
  EXPECT_EQ(probs[0].size(), model.meta.object_types.size());
  EXPECT_NEAR(sum, 1.0, 1e-6);
  expect_input_error([&] { sampler.object_scores(l, {3}); }, "outside the layout");
}

// --- bad input ---------------------------------------------------------------------

TEST_F(SamplerTest, UnknownClassIsAnInputError) {
  expect_input_error(
      [] {
        condition_from_json(R"({"room_type": "bedroom", "objects": [{"class": "spaceship"}]})",
                            "c.json");
      },
      "unknown class 'spaceship'");
  SampleRequest r;
  r.floor = floor;
  r.condition = condition_from_json(R"({"objects": [{"class": "spaceship"}]})", "c.json");
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "unknown class 'spaceship'");
  r.condition.objects.push_back(ObjectCondition{});
  expect_input_error([&] { sampler.class_probabilities({r}); }, "must be complete");
  Layout l;
  l.room_type = "bedroom";
  l.floor = floor;
  l.objects = {{"spaceship", {0, 0.5f, 0}, {0.5f, 0.5f, 0.5f}, 0}};
  EXPECT_THROW(sampler.object_scores(l), InputError);
}

TEST_F(SamplerTest, ValueOutsideTheModelsBoundsIsAnInputError) {
  SampleRequest r;
  r.floor = floor;
  r.condition = condition_from_json(
      R"({"objects": [{"class": "table", "position": [50, null, 0]}]})", "c.json");
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "position.x = 50");
  r.condition = condition_from_json(R"({"objects": [{"size": {"y": 9.0}}]})", "c.json");
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "outside the model's range");
  expect_input_error(
      [] { condition_from_json(R"({"objects": [{"size": [1, -2, 1]}]})", "c.json"); },
      "must be > 0");
  expect_input_error(
      [] { condition_from_json(R"({"objects": [{"position": [1e9, 0, 0]}]})", "c.json"); },
      "out of range");
}

TEST_F(SamplerTest, MoreObjectsThanTheModelsMaximumIsAnInputError) {
  SampleRequest r;
  r.floor = floor;
  r.n_objects = 14;
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "at most 13");
  r.n_objects = 0;
  r.condition = condition_from_json(R"({"n_objects": 20})", "c.json");
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "at most 13");
  r.condition.n_objects = 0;
  r.condition.objects.assign(14, ObjectCondition{});
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "at most 13");
  r.condition.objects.assign(5, ObjectCondition{});
  r.n_objects = 3;
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "lists 5 objects but only 3");
}

TEST_F(SamplerTest, SelfContradictingConditionIsAnInputError) {
  expect_input_error(
      [] { condition_from_json(R"({"n_objects": 1, "objects": [{}, {}]})", "c.json"); },
      "n_objects (1) is smaller than the 2 objects listed");
  expect_input_error(
      [] {
        condition_from_json(R"({"objects": [{"size": [1, 1, 1], "half_size": [0.5, 0.5, 0.5]}]})",
                            "c.json");
      },
      "give size or half_size, not both");
  expect_input_error(
      [] { condition_from_json(R"({"objects": [{"yaw": 1, "yaw_deg": 50}]})", "c.json"); },
      "not both");
  expect_input_error([] { condition_from_json(R"({"objects": [{"colour": "red"}]})", "c.json"); },
                     "unknown field 'colour'");
  SampleRequest r;
  r.floor = test::test_floor();
  r.condition = condition_from_json(R"({"room_type": "livingroom"})", "c.json");
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "the model for bedroom");
  // Errors name the file.
  expect_input_error([] { condition_from_json("[1, 2]", "cond.json"); }, "cond.json");
}

TEST_F(SamplerTest, SceneWithoutAFloorPlanIsAnInputError) {
  SampleRequest r;  // no floor
  expect_input_error([&] { sampler.sample({r}, SamplingConfig{}); }, "no floor plan");
  r.condition.objects.push_back(ObjectCondition{});
  expect_input_error([&] { sampler.class_probabilities({r}); }, "no floor plan");
  Layout l;
  l.room_type = "bedroom";
  l.objects = {{"table", {0, 0.4f, 0}, {0.5f, 0.4f, 0.5f}, 0}};
  expect_input_error([&] { sampler.object_scores(l); }, "no floor plan");
  expect_input_error([&] { sampler.layout_nll(l); }, "no floor plan");
  expect_input_error(
      [] {
        scene_from_json(
            R"({"format": "cofs-scene", "version": 1, "room_type": "bedroom", "objects": []})",
            "s.json");
      },
      "floor");
}

TEST_F(SamplerTest, BadSamplingConfigIsAnInputError) {
  SampleRequest r;
  r.floor = floor;
  SamplingConfig cfg;
  cfg.temperature = 0;
  expect_input_error([&] { sampler.sample({r}, cfg); }, "temperature");
  cfg.temperature = 1;
  cfg.max_retries = -1;
  expect_input_error([&] { sampler.sample({r}, cfg); }, "max-retries");
  expect_input_error([] { parse_refresh("always"); }, "token, object or once");
  expect_input_error([] { parse_guard_choice("yes", "--guard-chairs"); }, "model, on or off");
  EXPECT_FALSE(parse_guard_choice("model", "x").has_value());
  EXPECT_TRUE(*parse_guard_choice("on", "x"));
  EXPECT_FALSE(*parse_guard_choice("off", "x"));
  EXPECT_STREQ(guard_choice_name(parse_guard_choice("model", "x")), "model");
  // Unset, the choice is the checkpoint's (ModelMeta::guard_chairs; off for this model).
  EXPECT_FALSE(*sampler.resolved(cfg).guard_chairs);
  cfg.guard_chairs = true;
  EXPECT_TRUE(*sampler.resolved(cfg).guard_chairs);
}

// SamplingConfig::guard_chairs: a set of two or more chairs drawn without a table gets one
// (the first chair's slot becomes the table table_for_chairs names, drawn before the other
// chairs), and no layout keeps a chair at no table. The untrained model draws its classes at
// random, with the class head's bias turned towards chairs and away from every table they go with.
TEST_F(SamplerTest, ChairTestDrawsATableForChairsThatHaveNone) {
  LoadedModel m = test::tiny_model();
  test::bias_classes(m, [](const std::string& label) {
    return label == "chair" ? 4.0 : is_chair_table(label) ? -20.0 : 0.0;
  });
  Sampler chairs_model(m, torch::kCPU);
  std::vector<SampleRequest> reqs(48);
  for (auto& r : reqs) {  // a large room: chairs drawn at random mostly fit
    r.floor = FloorPlan::from_points({{-3, -3}, {3, -3}, {3, 3}, {-3, 3}});
    r.n_objects = 6;
  }
  auto at_no_table = [](const Layout& l, const Object& o) {
    return is_table_chair(o.label) && std::none_of(l.objects.begin(), l.objects.end(),
                                                   [&](const Object& t) { return chair_at(o, t); });
  };
  // Layouts with two or more chairs at no table and no table a chair goes with.
  auto tableless_sets = [&](const std::vector<Layout>& ls) {
    int n = 0;
    for (const Layout& l : ls) {
      const auto chairs = std::count_if(l.objects.begin(), l.objects.end(),
                                        [&](const Object& o) { return at_no_table(l, o); });
      const bool table = std::any_of(l.objects.begin(), l.objects.end(),
                                     [](const Object& o) { return is_chair_table(o.label); });
      n += chairs >= 2 && !table;
    }
    return n;
  };
  SamplingConfig cfg;
  cfg.seed = 3;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 16;
  cfg.guard_orientation = false;  // the untrained model's yaws and heights are anything
  cfg.guard_heights = false;
  cfg.guard_chairs = false;
  SampleStats st_off, st_on;
  const std::vector<Layout> off = chairs_model.sample(reqs, cfg, &st_off);
  cfg.guard_chairs = true;
  const std::vector<Layout> on = chairs_model.sample(reqs, cfg, &st_on);
  EXPECT_GT(tableless_sets(off), 0);  // the case the table is for
  EXPECT_EQ(st_off.tables_added, 0);
  EXPECT_GT(st_on.tables_added, 0);
  int bad = 0;
  for (const Layout& l : on) {
    ASSERT_FALSE(l.objects.empty());
    for (const Object& o : l.objects) bad += at_no_table(l, o);
  }
  EXPECT_EQ(bad, 0);
}

// After half the retries the guard draws an object's class again and counts it by the class
// given up (SampleStats::classes_redrawn, ..._by_label); the room's lone key piece keeps its
// class through every retry and is not counted.
TEST_F(SamplerTest, GuardCountsTheClassesItDrawsAgainButKeepsTheKeyPiece) {
  // Every free object of class `only`; two fixed wardrobes in a 2 x 2 m room, then one free
  // object: the untrained model's draws mostly fall off the floor, so half the retries fail.
  auto run = [&](const std::string& only) {
    LoadedModel m = test::tiny_model();
    test::bias_classes(m, [&](const std::string& label) { return label == only ? 20.0 : -20.0; });
    Sampler biased(m, torch::kCPU);
    std::vector<SampleRequest> reqs(16);
    for (auto& r : reqs) {
      r.floor = FloorPlan::from_points({{-1, -1}, {1, -1}, {1, 1}, {-1, 1}});
      for (float x : {-0.6f, 0.6f}) {
        r.condition.objects.push_back(ObjectCondition::from_object(
            {"wardrobe", {x, 0.4f, 0.6f}, {0.25f, 0.4f, 0.25f}, 0.0f}));
      }
      r.n_objects = 3;
    }
    SamplingConfig cfg;
    cfg.seed = 5;
    cfg.refresh = Refresh::kOnce;
    cfg.max_retries = 8;
    cfg.guard_orientation = false;  // the untrained model's yaws and heights are anything
    cfg.guard_heights = false;
    cfg.guard_rules = false;
    cfg.guard_relations = false;
    SampleStats st;
    biased.sample(reqs, cfg, &st);
    return st;
  };
  const SampleStats desks = run("desk");
  EXPECT_GT(desks.retries, 16);  // the case: objects that do not fit at once
  EXPECT_GT(desks.classes_redrawn, 0);
  ASSERT_EQ(desks.classes_redrawn_by_label.size(), 1u);
  EXPECT_EQ(desks.classes_redrawn_by_label.at("desk"), desks.classes_redrawn);
  EXPECT_LE(desks.classes_redrawn, 16);        // once an object, not once a retry
  const SampleStats beds = run("double_bed");  // the bedroom's key piece
  EXPECT_GT(beds.retries, 16);
  EXPECT_EQ(beds.classes_redrawn, 0);
  EXPECT_TRUE(beds.classes_redrawn_by_label.empty());
}

// SamplingConfig::snap_yaw_deg: with the guard, a drawn yaw near the walls' directions is put
// on them but a chair's (the untrained model's yaws are spread, so some land within 5
// degrees); the raw
// sampler is untouched; a fixed yaw near them stays as given (CompletionKeeps... above).
TEST_F(SamplerTest, GuardTurnsYawsNearTheWallsOntoThem) {
  std::vector<SampleRequest> reqs(24);
  for (auto& r : reqs) {
    r.floor = floor;
    r.n_objects = 6;
  }
  constexpr double kDeg = deg_to_rad(1.0);
  auto near_walls = [&](const std::vector<Layout>& ls, double tol) {
    int n = 0;  // yaws off the walls by more than tol, up to 5 degrees
    for (const auto& l : ls) {
      for (const auto& o : l.objects) {
        if (is_angled_seat(o.label)) continue;  // chairs are left as drawn
        const double off = std::abs(yaw_off_walls(o.yaw, l.floor));
        n += off > tol && off <= 5.0 * kDeg;
      }
    }
    return n;
  };
  SamplingConfig cfg;
  cfg.seed = 3;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 1;
  cfg.drop_unresolved = false;
  cfg.snap_yaw_deg = 0.0;
  SampleStats st_off, st_on;
  const auto off = sampler.sample(reqs, cfg, &st_off);
  cfg.snap_yaw_deg = 5.0;
  const auto on = sampler.sample(reqs, cfg, &st_on);
  const int before = near_walls(off, 1e-5), after = near_walls(on, 1e-5);
  std::cout << "yaws 0-5 degrees off the walls: " << before << " without snapping, " << after
            << " with it (" << st_on.snapped << " yaw draws snapped)\n";
  EXPECT_GT(before, 0);  // the case the option is for
  EXPECT_EQ(after, 0);
  EXPECT_EQ(st_off.snapped, 0);
  EXPECT_GT(st_on.snapped, 0);
  // The raw sampler (no guard) is the paper's: the option changes nothing there.
  cfg.max_retries = 0;
  const auto raw_on = sampler.sample(reqs, cfg);
  cfg.snap_yaw_deg = 0.0;
  const auto raw_off = sampler.sample(reqs, cfg);
  for (size_t i = 0; i < reqs.size(); ++i)
    EXPECT_EQ(scene_to_json(raw_on[i]), scene_to_json(raw_off[i])) << "layout " << i;
  cfg.snap_yaw_deg = 45.0;
  expect_input_error([&] { sampler.sample(reqs, cfg); }, "snap-yaw");
}

// --- with the trained model -----------------------------------------------------------

int count_problems(const Layout& l, const SamplingConfig& cfg) {
  int n = 0;
  for (size_t j = 0; j < l.objects.size(); ++j) {
    const Object& o = l.objects[j];
    if (!is_ceiling_object(o.label)) {
      for (size_t i = 0; i < j; ++i) {
        if (is_ceiling_object(l.objects[i].label)) continue;
        n += overlap_area(o, l.objects[i]) > cfg.collision_area &&
             vertical_overlap(o, l.objects[i]) > 0.05;
      }
    }
    n += outside_distance(o, l.floor) > cfg.outside_margin;
  }
  return n;
}

// n requests for k objects each on the test floor.
std::vector<SampleRequest> test_floor_requests(size_t n, int k) {
  std::vector<SampleRequest> reqs(n);
  for (auto& r : reqs) {
    r.floor = test::test_floor();
    r.n_objects = k;
  }
  return reqs;
}

// The shipped bedroom model, loaded once for the suite; its tests skip without it.
class SamplerTrained : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const fs::path path = test::shipped_bedroom_model();
    if (fs::exists(path))
      model_ = std::make_unique<LoadedModel>(load_checkpoint(path, torch::kCPU));
  }
  static void TearDownTestSuite() { model_.reset(); }
  void SetUp() override {
    if (!model_)
      GTEST_SKIP() << "needs the shipped model " << test::shipped_bedroom_model()
                   << " (see OutlierTest for the failure)";
    sampler_ = std::make_unique<Sampler>(*model_, torch::kCPU);
  }
  static std::unique_ptr<LoadedModel> model_;
  std::unique_ptr<Sampler> sampler_;
};
std::unique_ptr<LoadedModel> SamplerTrained::model_;

TEST_F(SamplerTrained, MaxRetriesReducesCollisionsOnAverage) {
  Sampler& s = *sampler_;
  const std::vector<SampleRequest> reqs = test_floor_requests(16, 7);
  SamplingConfig cfg;
  cfg.seed = 21;
  SampleStats st0, st1;
  const auto plain = s.sample(reqs, cfg, &st0);
  cfg.max_retries = 4;
  const auto retried = s.sample(reqs, cfg, &st1);
  double p0 = 0, p1 = 0;
  for (const auto& l : plain) p0 += count_problems(l, cfg);
  for (const auto& l : retried) p1 += count_problems(l, cfg);
  p0 /= static_cast<double>(reqs.size());
  p1 /= static_cast<double>(reqs.size());
  std::cout << "collisions + outside per layout: " << p0 << " without retries (" << st0.seconds
            << " s), " << p1 << " with --max-retries 4 (" << st1.seconds << " s, " << st1.retries
            << " objects resampled, " << st1.unresolved << " unresolved)\n";
  EXPECT_GT(st1.retries, 0);
  EXPECT_LT(p1, p0);
}

// Share of wall-standing objects (beds, wardrobes, ...) whose back faces the nearest wall.
double orientation_share(const std::vector<Layout>& layouts) {
  int n = 0, ok = 0;
  for (const auto& l : layouts) {
    for (const auto& o : l.objects) {
      if (!is_wall_standing(o.label)) continue;
      ++n;
      ok += back_faces_nearest_wall(o, l.floor);
    }
  }
  return n > 0 ? static_cast<double>(ok) / n : 1.0;
}

TEST_F(SamplerTrained, GuardTurnsWallFurnitureToFaceTheRoom) {
  Sampler& s = *sampler_;
  const std::vector<SampleRequest> reqs = test_floor_requests(16, 6);
  SamplingConfig cfg;
  cfg.seed = 5;
  cfg.refresh = Refresh::kOnce;
  const double raw = orientation_share(s.sample(reqs, cfg));
  cfg.max_retries = 8;
  cfg.guard_relations = false;  // its against-a-wall test also turns wall furniture round
  cfg.key_piece_first = false;  // the rooms it draws again are other rooms for each arm
  cfg.guard_orientation = false;
  SampleStats st_off, st_on;
  const double off = orientation_share(s.sample(reqs, cfg, &st_off));
  cfg.guard_orientation = true;
  const double on = orientation_share(s.sample(reqs, cfg, &st_on));
  std::cout << "wall objects with their back to the nearest wall: raw " << raw
            << ", guard without orientation " << off << " (" << st_off.retries
            << " resampled), guard " << on << " (" << st_on.retries << " resampled, "
            << st_on.unresolved << " unresolved; "
            << st_on.retries_by_test[static_cast<size_t>(GuardTest::kOrientation)]
            << " of them by the orientation test)\n";
  // The orientation test's own rejections (the totals of the two arms part with their random
  // streams at the first extra rejection, so they are not compared).
  const auto orientation = static_cast<size_t>(GuardTest::kOrientation);
  EXPECT_EQ(st_off.retries_by_test[orientation], 0);
  EXPECT_GT(st_on.retries_by_test[orientation], 0);
  int64_t by_test = 0;
  for (int64_t n : st_on.retries_by_test) by_test += n;
  EXPECT_EQ(by_test, st_on.retries);
  EXPECT_GE(on, 0.9);
  EXPECT_GT(on, off);
}

// Violations of the rules checker's overlap, outside_floor and below_floor rules (the
// tests SamplingConfig::guard_rules enforces).
bool physical_rule(const Layout&, const RuleViolation& v) {
  return v.rule == "overlap" || v.rule == "outside_floor" || v.rule == "below_floor";
}

int rule_breaks(const std::vector<Layout>& layouts) {
  return test::count_violations(layouts, physical_rule);
}

TEST_F(SamplerTrained, GuardRulesLeaveNoOverlapOrObjectOutsideTheFloor) {
  SamplingConfig cfg;
  cfg.seed = 9;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 16;
  cfg.guard_relations = false;  // the rules' physical tests alone (their own test below)
  const auto [off, on, st_off, st_on] = test::guard_switch(
      *sampler_, test_floor_requests(16, 7), cfg, &SamplingConfig::guard_rules, physical_rule);
  std::cout << "rules' overlap / outside_floor / below_floor violations: guard without the rules "
            << off << " (" << st_off.retries << " resampled, " << st_off.dropped
            << " dropped), with them " << on << " (" << st_on.retries << " resampled, "
            << st_on.dropped << " dropped, " << st_on.unresolved << " unresolved)\n";
  EXPECT_GT(off, 0);  // the case the option is for
  // The rules add tests, so the guard usually resamples more often, but the two arms'
  // random streams part at the first extra rejection, so the totals are not ordered (59
  // and 59 with session 24's bedroom.pt, 19 violations -> 0; 35 without and 31 with them
  // with session 27's and its yaw snap, 15 -> 0): what the option must do is below.
  EXPECT_GT(st_on.retries, 0);
  // What is left comes from objects the guard kept unresolved (a lone bed), each in at
  // most a few violations.
  EXPECT_LE(on, 4 * st_on.unresolved);
  EXPECT_LT(on, off);
}

// Violations of the rules checker's relations (the tests SamplingConfig::guard_relations
// enforces).
bool relation_rule(const Layout&, const RuleViolation& v) {
  return v.rule == "wall_objects_against_wall" || v.rule == "bed_against_wall" ||
         v.rule == "nightstand_near_bed" || v.rule == "chair_faces_table" ||
         v.rule == "sofa_faces_tv";
}

TEST_F(SamplerTrained, GuardRelationsPutWallFurnitureAtTheWallAndNightstandsByTheBed) {
  SamplingConfig cfg;
  cfg.seed = 21;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 16;
  const auto [off, on, st_off, st_on] = test::guard_switch(
      *sampler_, test_floor_requests(16, 11), cfg, &SamplingConfig::guard_relations, relation_rule);
  std::cout << "relation violations: guard without the relations " << off << " (" << st_off.retries
            << " resampled, " << st_off.dropped << " dropped), with them " << on << " ("
            << st_on.retries << " resampled, " << st_on.dropped << " dropped, " << st_on.unresolved
            << " unresolved)\n";
  EXPECT_GT(off, 0);  // the case the option is for
  const auto relation = static_cast<size_t>(GuardTest::kRelation);
  EXPECT_EQ(st_off.retries_by_test[relation], 0);
  EXPECT_GT(st_on.retries_by_test[relation], 0);
  // Left: objects the guard kept unresolved, and nightstands drawn before any bed.
  EXPECT_LT(on, off);
}

// Same classes, positions and yaws, object by object.
bool same_layouts(const std::vector<Layout>& a, const std::vector<Layout>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].objects.size() != b[i].objects.size()) return false;
    for (size_t j = 0; j < a[i].objects.size(); ++j) {
      const Object &x = a[i].objects[j], &y = b[i].objects[j];
      if (x.label != y.label || x.position.x != y.position.x || x.position.z != y.position.z ||
          x.yaw != y.yaw)
        return false;
    }
  }
  return true;
}

// SamplingConfig::key_piece_first: with the guard, an unconditioned layout's first object
// is a bed; a layout with a fixed token, and the raw sampler, are left as they were.
TEST_F(SamplerTrained, KeyPieceFirstStartsEveryUnconditionedBedroomWithABed) {
  Sampler& s = *sampler_;
  std::vector<SampleRequest> reqs = test_floor_requests(16, 6);
  for (size_t i = 0; i < reqs.size(); ++i) reqs[i].n_objects = 3 + static_cast<int>(i % 5);
  SamplingConfig cfg;
  cfg.seed = 13;
  cfg.refresh = Refresh::kOnce;
  cfg.max_retries = 4;
  cfg.key_piece_first = false;
  const auto off = s.sample(reqs, cfg);
  cfg.key_piece_first = true;
  const auto on = s.sample(reqs, cfg);
  int off_first = 0, on_first = 0, on_bed = 0;
  for (size_t i = 0; i < reqs.size(); ++i) {
    ASSERT_FALSE(off[i].objects.empty());
    ASSERT_FALSE(on[i].objects.empty());
    off_first += is_bed(off[i].objects[0].label);
    on_first += is_bed(on[i].objects[0].label);
    on_bed += std::any_of(on[i].objects.begin(), on[i].objects.end(),
                          [](const Object& o) { return is_bed(o.label); });
  }
  std::cout << "layouts starting with a bed: " << off_first << " of 16 without, " << on_first
            << " with key_piece_first (" << on_bed << " with a bed at all)\n";
  EXPECT_LT(off_first, 16);  // the model starts with other objects too
  EXPECT_EQ(on_first, 16);
  EXPECT_EQ(on_bed, 16);
  // A fixed token (a nightstand's size, its class free): no class is forced.
  ObjectCondition oc;
  oc.values[kSx] = 0.25f;  // half sizes, metres
  oc.values[kSy] = 0.25f;
  oc.values[kSz] = 0.2f;
  for (auto& r : reqs) r.condition.objects = {oc};
  const auto cond_on = s.sample(reqs, cfg);
  cfg.key_piece_first = false;
  EXPECT_TRUE(same_layouts(cond_on, s.sample(reqs, cfg)));
  // The raw sampler is the paper's whatever the switch.
  reqs = test_floor_requests(4, 6);
  cfg.max_retries = 0;
  const auto raw_off = s.sample(reqs, cfg);
  cfg.key_piece_first = true;
  EXPECT_TRUE(same_layouts(raw_off, s.sample(reqs, cfg)));
}

// SamplingConfig::exact_retries: by default a retry of the token sampler encodes once
// (as --refresh object), not before each of its tokens; the first draw of every object
// is the paper's either way, so without retries the switch changes nothing.
TEST_F(SamplerTrained, GuardRetriesEncodeOncePerRetryUnlessExact) {
  Sampler& s = *sampler_;
  const std::vector<SampleRequest> reqs = test_floor_requests(8, 7);
  SamplingConfig cfg;
  cfg.seed = 13;
  cfg.max_retries = 16;
  SampleStats fast, exact;
  const auto a = s.sample(reqs, cfg, &fast);
  cfg.exact_retries = true;
  const auto b = s.sample(reqs, cfg, &exact);
  std::cout << "encoder / decoder runs: retries once per retry " << fast.encoder_runs << " / "
            << fast.decoder_runs << " (" << fast.retries << " resampled, " << fast.seconds
            << " s), exact " << exact.encoder_runs << " / " << exact.decoder_runs << " ("
            << exact.retries << " resampled, " << exact.seconds << " s)\n";
  ASSERT_GT(fast.retries, 0);
  ASSERT_GT(exact.retries, 0);
  // The exact sampler encodes before every token step; the retries here do not.
  EXPECT_EQ(exact.encoder_runs, exact.decoder_runs);
  EXPECT_LT(fast.encoder_runs, fast.decoder_runs);
  EXPECT_LT(static_cast<double>(fast.encoder_runs) / static_cast<double>(fast.decoder_runs),
            static_cast<double>(exact.encoder_runs) / static_cast<double>(exact.decoder_runs));
  // Both are guarded as well.
  EXPECT_LE(rule_breaks(a), 4 * fast.unresolved);
  EXPECT_LE(rule_breaks(b), 4 * exact.unresolved);
  // No retries: the same layouts with the switch on or off.
  cfg.max_retries = 0;
  cfg.exact_retries = false;
  const auto c = s.sample(reqs, cfg);
  cfg.exact_retries = true;
  EXPECT_TRUE(same_layouts(c, s.sample(reqs, cfg)));
}

}  // namespace
}  // namespace cofs
