// Large sampling requests in chunks of bounded size (issue 13: `generate --num 512` in one
// Sampler::sample call grew faster than N in time and memory, with no progress output).
// sample_in_chunks() hands the requests to Sampler::sample `chunk` at a time, so time is
// linear in N and memory bounded by one chunk's batch, and reports progress after each
// chunk. It is not a scheduler: the chunks run one after the other on the caller's thread.
//
// Determinism. Chunk c (requests [c * chunk, (c + 1) * chunk)) is sampled with the seed
// chunk_seed(cfg.seed, c), and nothing else carries over between chunks, so:
// - the same requests, cfg and chunk size give the same layouts, byte for byte;
// - chunk c's layouts are exactly Sampler::sample(its requests, cfg with seed
//   chunk_seed(cfg.seed, c)): the same whether that chunk is sampled alone or with the
//   others;
// - chunk_seed(seed, 0) == seed, so N <= chunk gives what one Sampler::sample call gives;
// - within a chunk a layout still depends on the other requests of its batch (they
//   share the random stream), and a different chunk size regroups the requests, so it
//   gives different (equally valid) layouts beyond the first chunk.
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "layout/layout.h"
#include "sample/sampler.h"

namespace cofs {

inline constexpr int kDefaultSampleChunk = 32;  // requests per Sampler::sample call

// Called after each chunk with the layouts done so far and the total.
using SampleProgress = std::function<void(int64_t done, int64_t total)>;

struct ChunkedSample {
  std::vector<Layout> layouts;   // one per request sampled, in request order
  std::vector<int64_t> indices;  // the request index of each layout (all of them unsharded)
  SampleStats stats;             // summed over the chunks (seconds: the chunks' sum)
};

// Shard `index` of `count` (see the top of the file).
struct Shard {
  int index = 0;
  int count = 1;
  bool whole() const { return count == 1; }
  bool owns_chunk(uint64_t chunk) const {
    return static_cast<int>(chunk % static_cast<uint64_t>(count)) == index;
  }
  // How many of n items, in chunks of `chunk`, fall in the chunks this shard owns.
  int64_t owned_items(size_t n, size_t chunk) const {
    int64_t owned = 0;
    for (size_t start = 0, c = 0; start < n; start += chunk, ++c) {
      if (owns_chunk(c)) owned += static_cast<int64_t>(std::min(n, start + chunk) - start);
    }
    return owned;
  }
  std::string str() const { return std::to_string(index) + "/" + std::to_string(count); }
};
// "I/N" with 0 <= I < N <= 65536; InputError naming the text otherwise.
Shard parse_shard(const std::string& text);

// The seed of chunk `index`: `seed` itself for chunk 0, a SplitMix64 mix of both after.
uint64_t chunk_seed(uint64_t seed, uint64_t index);

// One layout per request, sampled `chunk` requests at a time (see the top of the file).
// InputError for chunk < 1, and the errors of Sampler::sample (a bad request is named by
// its index among all the requests); every request is validated before any sampling.
ChunkedSample sample_in_chunks(Sampler& sampler, const std::vector<SampleRequest>& requests,
                               const SamplingConfig& cfg, int chunk = kDefaultSampleChunk,
                               const SampleProgress& progress = {}, const Shard& shard = {});

}  // namespace cofs
