// libFuzzer target: parse_split_csv on arbitrary text. InputError is fine; anything
// else is a bug. What parses must format and re-parse to the same map.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.h"
#include "data/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto m = cofs::parse_split_csv(text, "fuzz.csv");
    std::vector<std::pair<std::string, std::string>> rows(m.begin(), m.end());
    if (cofs::parse_split_csv(cofs::format_split_csv(rows), "roundtrip.csv") != m) __builtin_trap();
  } catch (const cofs::InputError&) {
  }
  return 0;
}
