// libFuzzer target: DatasetStats::parse (dataset_stats.txt JSON) on arbitrary text.
// InputError is fine; anything else is a bug. Parsed stats must write and re-parse.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.h"
#include "data/dataset_stats.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const cofs::DatasetStats s = cofs::DatasetStats::parse(text, "fuzz_stats.txt");
    const cofs::AttrBounds b = s.bounds();
    for (int k = 0; k < cofs::kNumAttrs; ++k) (void)b.denormalize(k, b.normalize(k, 0.5f));
    (void)cofs::DatasetStats::parse(s.to_json(), "roundtrip");
  } catch (const cofs::InputError&) {
  }
  return 0;
}
