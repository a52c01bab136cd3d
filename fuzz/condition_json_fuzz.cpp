// libFuzzer target: condition files (--condition C.json). Anything but InputError escaping
// the parser, or a crash, is a bug; an accepted condition must serialise and parse back.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/error.h"
#include "layout/condition.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  cofs::LayoutCondition c;
  try {
    c = cofs::condition_from_json(text, "fuzz.json");
  } catch (const cofs::InputError&) {
    return 0;
  }
  const std::string again = cofs::condition_to_json(c);
  try {
    const cofs::LayoutCondition back = cofs::condition_from_json(again, "again.json");
    if (back.objects.size() != c.objects.size()) std::abort();
  } catch (const cofs::InputError&) {
    std::abort();  // what we write must read back
  }
  return 0;
}
