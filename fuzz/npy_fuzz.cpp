// libFuzzer target: parse_npy on arbitrary bytes. An InputError is the expected answer
// to bad input; any other exception, a crash or a sanitizer report is a bug. A parsed
// array must survive its typed views and a serialize/parse round trip.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "core/error.h"
#include "data/npz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  try {
    const cofs::NpyArray a = cofs::parse_npy(bytes, "fuzz.npy");
    if (a.dtype == cofs::DType::kU) {
      (void)a.to_strings("fuzz");
    } else {
      (void)a.to_double("fuzz");
    }
    const cofs::NpyArray b = cofs::parse_npy(cofs::serialize_npy(a), "roundtrip.npy");
    if (b.data != a.data || b.shape != a.shape) __builtin_trap();
  } catch (const cofs::InputError&) {
  }
  return 0;
}
