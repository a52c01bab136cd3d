// sample_in_chunks with a tiny untrained model: N valid layouts in request order, the same
// seed giving the same bytes, each chunk exactly what Sampler::sample gives for it alone
// (seed chunk_seed), the stats summed over the chunks, progress after every chunk, and
// bad input refused before any sampling.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "layout/scene_json.h"
#include "sample/chunked.h"
#include "sample/sampler.h"
#include "sample_test_util.h"

namespace cofs {
namespace {

class ChunkedTest : public ::testing::Test {
 protected:
  // 20 requests: counts drawn from the model's histogram or given, some with a fixed class.
  std::vector<SampleRequest> requests() const {
    std::vector<SampleRequest> reqs(20);
    for (size_t i = 0; i < reqs.size(); ++i) {
      reqs[i].floor = test::test_floor();
      reqs[i].n_objects = i % 3 == 0 ? 0 : 2 + static_cast<int>(i % 4);
      if (i % 5 == 1) {
        reqs[i].condition.objects.push_back(ObjectCondition{});
        reqs[i].condition.objects.back().label = "double_bed";
      }
    }
    return reqs;
  }
  SamplingConfig config() const {
    SamplingConfig cfg;
    cfg.seed = 11;
    cfg.refresh = Refresh::kOnce;  // chunking does not depend on the refresh mode; this is fast
    cfg.max_retries = 2;           // the untrained model collides: retries to sum
    cfg.drop_unresolved = false;   // every layout keeps its k objects
    // One sampler pass per chunk: the rooms key_piece_first draws again are passes of their own.
    cfg.key_piece_first = false;
    return cfg;
  }
  LoadedModel model = test::tiny_model();
  Sampler sampler{model, torch::kCPU};
};

TEST_F(ChunkedTest, ReturnsEveryLayoutValidSameSeedSameBytesStatsSummed) {
  const auto reqs = requests();
  const SamplingConfig cfg = config();
  std::vector<std::pair<int64_t, int64_t>> calls;
  const ChunkedSample a = sample_in_chunks(
      sampler, reqs, cfg, 8, [&](int64_t done, int64_t total) { calls.emplace_back(done, total); });
  ASSERT_EQ(a.layouts.size(), reqs.size());
  const std::vector<std::pair<int64_t, int64_t>> expected_calls = {{8, 20}, {16, 20}, {20, 20}};
  EXPECT_EQ(calls, expected_calls);

  int64_t objects = 0;
  for (size_t i = 0; i < a.layouts.size(); ++i) {
    const Layout& l = a.layouts[i];
    EXPECT_NO_THROW(validate_layout(l)) << "layout " << i;
    if (reqs[i].n_objects > 0) {
      EXPECT_EQ(static_cast<int>(l.objects.size()), reqs[i].n_objects);
    }
    if (!reqs[i].condition.objects.empty()) {
      EXPECT_EQ(l.objects.front().label, "double_bed");
    }
    for (const auto& o : l.objects) {
      EXPECT_NE(std::find(model.meta.object_types.begin(), model.meta.object_types.end(), o.label),
                model.meta.object_types.end());
      for (float v : attr_values(o)) EXPECT_TRUE(std::isfinite(v));
    }
    objects += static_cast<int64_t>(l.objects.size());
  }

  // Same seed, same bytes.
  const ChunkedSample b = sample_in_chunks(sampler, reqs, cfg, 8);
  ASSERT_EQ(b.layouts.size(), a.layouts.size());
  for (size_t i = 0; i < a.layouts.size(); ++i) {
    EXPECT_EQ(scene_to_json(a.layouts[i]), scene_to_json(b.layouts[i])) << "layout " << i;
  }

  // Each chunk alone, through Sampler::sample with its chunk seed: the same layouts, and
  // the chunked stats are the sums of these calls.
  SampleStats sum;
  for (size_t c = 0, start = 0; start < reqs.size(); ++c, start += 8) {
    const size_t end = std::min(reqs.size(), start + 8);
    SamplingConfig cc = cfg;
    cc.seed = chunk_seed(cfg.seed, c);
    SampleStats st;
    const auto alone = sampler.sample({reqs.begin() + static_cast<std::ptrdiff_t>(start),
                                       reqs.begin() + static_cast<std::ptrdiff_t>(end)},
                                      cc, &st);
    for (size_t i = start; i < end; ++i) {
      EXPECT_EQ(scene_to_json(alone[i - start]), scene_to_json(a.layouts[i])) << "layout " << i;
    }
    sum += st;
  }
  EXPECT_EQ(a.stats.layouts, 20);
  EXPECT_EQ(a.stats.objects, objects);
  EXPECT_EQ(a.stats.objects, sum.objects);
  EXPECT_EQ(a.stats.retries, sum.retries);
  EXPECT_GT(a.stats.retries, 0);
  EXPECT_EQ(a.stats.unresolved, sum.unresolved);
  EXPECT_EQ(a.stats.redrawn, sum.redrawn);
  EXPECT_EQ(a.stats.encoder_runs, sum.encoder_runs);
  EXPECT_EQ(a.stats.encoder_runs, 3);  // refresh once: one encoder pass per chunk
  EXPECT_EQ(a.stats.decoder_runs, sum.decoder_runs);
  EXPECT_GT(a.stats.seconds, 0.0);
}

TEST_F(ChunkedTest, OneChunkIsOneSamplerCall) {
  const auto reqs = requests();
  const SamplingConfig cfg = config();
  EXPECT_EQ(chunk_seed(cfg.seed, 0), cfg.seed);
  EXPECT_NE(chunk_seed(cfg.seed, 1), cfg.seed + 1);  // chunk 1 is not the next --seed
  const ChunkedSample a = sample_in_chunks(sampler, reqs, cfg, 32);
  SampleStats st;
  const auto b = sampler.sample(reqs, cfg, &st);
  ASSERT_EQ(a.layouts.size(), b.size());
  for (size_t i = 0; i < b.size(); ++i) {
    EXPECT_EQ(scene_to_json(a.layouts[i]), scene_to_json(b[i])) << "layout " << i;
  }
  EXPECT_EQ(a.stats.decoder_runs, st.decoder_runs);
}

TEST_F(ChunkedTest, ShardsAreDisjointAndTogetherTheWholeRun) {
  const auto reqs = requests();
  const SamplingConfig cfg = config();
  const ChunkedSample whole = sample_in_chunks(sampler, reqs, cfg, 8);
  ASSERT_EQ(whole.indices.size(), reqs.size());
  std::vector<int> seen(reqs.size(), 0);
  for (int i = 0; i < 2; ++i) {
    const ChunkedSample part =
        sample_in_chunks(sampler, reqs, cfg, 8, {}, parse_shard(std::to_string(i) + "/2"));
    ASSERT_EQ(part.layouts.size(), part.indices.size());
    for (size_t j = 0; j < part.layouts.size(); ++j) {
      const auto idx = static_cast<size_t>(part.indices[j]);
      EXPECT_EQ(static_cast<int>(idx / 8 % 2), i);  // chunk idx / 8 belongs to shard i
      ++seen[idx];
      EXPECT_EQ(scene_to_json(part.layouts[j]), scene_to_json(whole.layouts[idx]))
          << "request " << idx;
    }
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), static_cast<long>(reqs.size()));
  // More shards than chunks: the extra shards get nothing.
  EXPECT_TRUE(sample_in_chunks(sampler, reqs, cfg, 8, {}, parse_shard("5/6")).layouts.empty());
  for (const char* bad : {"", "1", "2/2", "-1/2", "a/b", "1/0", "0/70000", "1/2/3"}) {
    EXPECT_THROW(parse_shard(bad), InputError) << bad;
  }
}

TEST_F(ChunkedTest, BadInputIsRefusedBeforeAnySampling) {
  auto reqs = requests();
  EXPECT_THROW(sample_in_chunks(sampler, reqs, config(), 0), InputError);
  reqs[17].n_objects = 99;  // more than the model's 13, in the third chunk
  int progress_calls = 0;
  try {
    sample_in_chunks(sampler, reqs, config(), 8, [&](int64_t, int64_t) { ++progress_calls; });
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("request 17"), std::string::npos) << e.what();
  }
  EXPECT_EQ(progress_calls, 0);
  EXPECT_TRUE(sample_in_chunks(sampler, {}, config(), 8).layouts.empty());
}

}  // namespace
}  // namespace cofs
