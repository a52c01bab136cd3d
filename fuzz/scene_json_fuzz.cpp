// libFuzzer target for the scene JSON reader (scene_from_json): any input must either
// parse into a valid layout or raise InputError. Any other exception, a crash, a leak or
// undefined behaviour is a bug. A parsed layout must also survive the writer and read
// back identically. Seeds: fuzz/corpus/scene_json/.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "core/error.h"
#include "layout/scene_json.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  cofs::Layout layout;
  try {
    layout = cofs::scene_from_json(text, "fuzz.json");
  } catch (const cofs::InputError&) {
    return 0;
  }
  // Accepted: the writer must produce a document that reads back to the same text.
  const std::string once = cofs::scene_to_json(layout, -1);
  const std::string twice = cofs::scene_to_json(cofs::scene_from_json(once, "round.json"), -1);
  if (once != twice) std::abort();
  return 0;
}
