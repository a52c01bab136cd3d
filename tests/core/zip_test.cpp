// Zip directory reading and CRC verification (src/core/zip): what guards checkpoints,
// whose LibTorch reader skips the CRCs. Archives made by serialize_npz (stored and
// deflated entries).
#include "core/zip.h"

#include <gtest/gtest.h>

#include "data/data_test_util.h"
#include "data/npz.h"

namespace cofs {
namespace {

Npz sample() {
  Npz z;
  z["a"] = NpyArray::from_float(std::vector<float>(300, 1.5f), {100, 3});
  z["b"] = NpyArray::from_uint8(std::vector<uint8_t>(5000, 7), {5000});
  return z;
}

TEST(Zip, ReadsTheDirectory) {
  const std::string b = serialize_npz(sample(), true);
  const ZipDirectory d = read_zip_directory(b, "f.zip");
  ASSERT_EQ(d.entries.size(), 2u);
  EXPECT_EQ(d.entries[0].name, "a.npy");
  EXPECT_EQ(d.entries[0].method, 8);
  EXPECT_EQ(d.entries[1].size, 128u + 5000u);
  EXPECT_NO_THROW(verify_zip_crcs(b, "f.zip"));
  EXPECT_NO_THROW(verify_zip_crcs(serialize_npz(sample(), false), "f.zip"));
}

TEST(Zip, EveryFlippedDataBitIsACrcOrDeflateError) {
  for (const bool compressed : {false, true}) {
    const std::string good = serialize_npz(sample(), compressed);
    const ZipDirectory d = read_zip_directory(good, "f.zip");
    const ZipEntry& entry = d.entries[1];
    const uint64_t data = zip_entry_data_offset(good, d, entry, "b.npy");
    for (uint64_t i = data; i < data + entry.compressed_size; i += 7) {
      std::string b = good;
      b[i] = static_cast<char>(b[i] ^ 0x01);
      EXPECT_INPUT_ERROR(verify_zip_crcs(b, "f.zip"), "f.zip: b.npy: ");
    }
  }
}

TEST(Zip, TruncatedOrGarbageIsAnInputError) {
  const std::string good = serialize_npz(sample(), false);
  EXPECT_INPUT_ERROR(verify_zip_crcs(good.substr(0, good.size() / 2), "f.zip"),
                     "f.zip: not a zip archive or truncated");
  EXPECT_INPUT_ERROR(verify_zip_crcs("not a zip archive at all, just some text", "f.zip"),
                     "f.zip: not a zip archive");
}

}  // namespace
}  // namespace cofs
