// Sampling in chunks of bounded size (see chunked.h).
#include "sample/chunked.h"

#include <algorithm>
#include <random>
#include <string>

#include "core/error.h"
#include "core/parse.h"
#include "core/seed.h"

namespace cofs {

uint64_t chunk_seed(uint64_t seed, uint64_t index) {
  // Not seed + index: that would give chunk 1 of --seed s the layouts of --seed s + 1.
  return index == 0 ? seed : splitmix64(seed ^ splitmix64(index));
}

Shard parse_shard(const std::string& text) {
  Shard s;
  const size_t slash = text.find('/');
  auto number = [&](const std::string& part, int* out) {
    if (part.find_first_not_of("0123456789") != std::string::npos) return false;  // no sign
    const auto v = parse_integer_in(part, 0, 65536);
    if (v) *out = static_cast<int>(*v);
    return v.has_value();
  };
  if (slash == std::string::npos || !number(text.substr(0, slash), &s.index) ||
      !number(text.substr(slash + 1), &s.count) || s.count < 1 || s.count > 65536 ||
      s.index >= s.count) {
    throw InputError("--shard must be I/N with 0 <= I < N <= 65536, got '" + text + "'");
  }
  return s;
}

ChunkedSample sample_in_chunks(Sampler& sampler, const std::vector<SampleRequest>& requests,
                               const SamplingConfig& cfg, int chunk, const SampleProgress& progress,
                               const Shard& shard) {
  if (chunk < 1) throw InputError("chunk must be >= 1, got " + std::to_string(chunk));
  cfg.validate();
  // Every request's object count, floor and room type before any work, so that a bad
  // request at the end of a long run fails at once (and is named by its index). The
  // counts drawn here are thrown away; each chunk draws its own.
  std::mt19937_64 unused(0);
  for (size_t i = 0; i < requests.size(); ++i) {
    sampler.resolve_count(requests[i], unused, "request " + std::to_string(i));
  }
  ChunkedSample out;
  out.layouts.reserve(requests.size());
  const size_t step = static_cast<size_t>(chunk);
  const int64_t total = shard.owned_items(requests.size(), step);
  int64_t done = 0;
  for (size_t start = 0, c = 0; start < requests.size(); start += step, ++c) {
    if (!shard.owns_chunk(c)) continue;
    const size_t end = std::min(requests.size(), start + step);
    const std::vector<SampleRequest> part(requests.begin() + static_cast<std::ptrdiff_t>(start),
                                          requests.begin() + static_cast<std::ptrdiff_t>(end));
    SamplingConfig cc = cfg;
    cc.seed = chunk_seed(cfg.seed, c);
    SampleStats st;
    std::vector<Layout> layouts;
    try {
      layouts = sampler.sample(part, cc, &st);
    } catch (const InputError& e) {
      if (start == 0 && end == requests.size()) throw;  // one chunk: the indices are right
      rethrow_with_context("requests " + std::to_string(start) + "-" + std::to_string(end - 1), e);
    }
    for (size_t i = 0; i < layouts.size(); ++i) {
      out.layouts.push_back(std::move(layouts[i]));
      out.indices.push_back(static_cast<int64_t>(start + i));
    }
    out.stats += st;
    done += static_cast<int64_t>(end - start);
    if (progress) progress(done, total);
  }
  return out;
}

}  // namespace cofs
