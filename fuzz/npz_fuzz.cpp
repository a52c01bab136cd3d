// libFuzzer target: parse_npz (zip central directory, ZIP64, inflate, CRC, npy) on
// arbitrary bytes. InputError is fine; anything else is a bug. Arrays that parse are
// converted and re-serialised.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.h"
#include "data/npz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    const cofs::Npz z = cofs::parse_npz(bytes, "fuzz.npz");
    for (const auto& [key, a] : z) {
      if (a.dtype == cofs::DType::kU) {
        (void)a.to_strings(key);
      } else {
        (void)a.to_float(key);
      }
    }
    const cofs::Npz back = cofs::parse_npz(cofs::serialize_npz(z, true), "roundtrip.npz");
    if (back.size() != z.size()) __builtin_trap();
  } catch (const cofs::InputError&) {
  }
  return 0;
}
