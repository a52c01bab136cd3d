// .npy / .npz: golden files written by real numpy (tests/fixtures/make_npz_fixtures.py),
// round trips, numpy reading what we write, and every kind of corrupt input.
#include "data/npz.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <map>

#include "core/file_io.h"
#include "data_test_util.h"

namespace cofs {
namespace {

using testing::fixture;
using testing::TempDir;

std::vector<float> arange_half(int n) {
  std::vector<float> v(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) v[static_cast<size_t>(i)] = 0.5f * static_cast<float>(i);
  return v;
}

TEST(Npy, ReadsHeaderVersions1To3) {
  for (const char* name : {"v1.npy", "v2.npy", "v3.npy"}) {
    SCOPED_TRACE(name);
    const NpyArray a = parse_npy(read_file(fixture(name)), name);
    EXPECT_EQ(a.dtype, DType::kF4);
    EXPECT_EQ(a.shape, (std::vector<int64_t>{3, 4}));
    EXPECT_EQ(a.to_float("a"), arange_half(12));
    EXPECT_EQ(a.to_double("a")[11], 5.5);
  }
}

TEST(Npy, ReadsUnicodeStringsAsUtf8) {
  const NpyArray a = parse_npy(read_file(fixture("strings.npy")), "strings.npy");
  EXPECT_EQ(a.dtype, DType::kU);
  EXPECT_EQ(a.shape, (std::vector<int64_t>{5}));
  const std::vector<std::string> want = {"bed", "", "caf\xc3\xa9", "\xe6\x97\xa5\xe6\x9c\xac",
                                         "\xf0\x9f\x9b\x8f lamp"};
  EXPECT_EQ(a.to_strings("s"), want);
}

TEST(Npy, RejectsUnsupportedArraysByName) {
  EXPECT_INPUT_ERROR(parse_npy(read_file(fixture("fortran.npy")), "fortran.npy"),
                     "fortran.npy: Fortran-order");
  EXPECT_INPUT_ERROR(parse_npy(read_file(fixture("big_endian.npy")), "b.npy"),
                     "dtype '>f4' is big-endian");
  EXPECT_INPUT_ERROR(parse_npy(read_file(fixture("structured.npy")), "s.npy"), "structured dtypes");
  EXPECT_INPUT_ERROR(parse_npy(read_file(fixture("object.npy")), "o.npy"),
                     "dtype '|O' is not supported");
  EXPECT_INPUT_ERROR(parse_npy(read_file(fixture("int16.npy")), "i.npy"),
                     "dtype '<i2' is not supported");
}

TEST(Npy, RejectsCorruptHeaders) {
  const std::string good = read_file(fixture("v1.npy"));
  EXPECT_INPUT_ERROR(parse_npy("", "x"), "x: not a .npy file");
  EXPECT_INPUT_ERROR(parse_npy("PK\x03\x04 not npy", "x"), "bad magic");
  EXPECT_INPUT_ERROR(parse_npy(good.substr(0, 40), "x"), "truncated .npy header");
  EXPECT_INPUT_ERROR(parse_npy(good.substr(0, good.size() - 1), "x"), "truncated array data");
  EXPECT_INPUT_ERROR(parse_npy(good + "x", "x"), "trailing bytes");
  std::string v9 = good;
  v9[6] = 9;
  EXPECT_INPUT_ERROR(parse_npy(v9, "x"), "unsupported .npy format version 9.0");

  auto with_header = [](const std::string& dict) {
    std::string s("\x93NUMPY\x01\x00", 8);
    s += static_cast<char>(dict.size() & 0xff);
    s += static_cast<char>(dict.size() >> 8);
    return s + dict;
  };
  EXPECT_INPUT_ERROR(parse_npy(with_header("{'descr': '<f4', 'shape': (1,), }\n"), "x"),
                     "lacks the key 'fortran_order'");
  EXPECT_INPUT_ERROR(
      parse_npy(with_header("{'descr': '<f4', 'fortran_order': False, 'shape': (1,), 'x': 1}"),
                "x"),
      "unexpected key 'x'");
  EXPECT_INPUT_ERROR(
      parse_npy(with_header("{'descr': '<f4', 'fortran_order': False, 'shape': (-1,)}"), "x"),
      "bad dimension");
  EXPECT_INPUT_ERROR(
      parse_npy(
          with_header(
              "{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999, 99999999999)}"),
          "x"),
      "too large");
  EXPECT_INPUT_ERROR(
      parse_npy(with_header("{'descr': '<f4', 'fortran_order': False, 'shape': (4000000000,)}"),
                "x"),
      "truncated array data");
  EXPECT_INPUT_ERROR(
      parse_npy(with_header("{'descr': '<f4', 'fortran_order': False, 'shape': (1,"), "x"),
      "npy header");
  EXPECT_INPUT_ERROR(
      parse_npy(with_header("{'descr': '<f4', 'fortran_order': 0, 'shape': ()}"), "x"),
      "fortran_order is not True/False");
  EXPECT_INPUT_ERROR(
      parse_npy(with_header("{'descr': '|b1', 'fortran_order': False, 'shape': ()}\x07"), "x"),
      "npy header");
  // Spacing, double quotes and key order do not matter; a bool byte > 1 is corrupt.
  const NpyArray ok =
      parse_npy(with_header("{ \"shape\" : ( 2 , ) ,\"fortran_order\":False,'descr':'|b1'}  \n") +
                    std::string("\x01\x00", 2),
                "x");
  EXPECT_EQ(ok.to_int("b"), (std::vector<int64_t>{1, 0}));
  EXPECT_INPUT_ERROR(
      parse_npy(with_header("{'descr': '|b1', 'fortran_order': False, 'shape': (1,)}") + "\x05",
                "x"),
      "bool array holds the byte 5");
}

void expect_all_dtypes(const Npz& z) {
  ASSERT_EQ(z.size(), 15u);
  EXPECT_EQ(z.at("f4").dtype, DType::kF4);
  EXPECT_EQ(z.at("f4").to_float("f4"), (std::vector<float>{1.5f, -2.25f, 3.0e10f}));
  EXPECT_EQ(z.at("f8").shape, (std::vector<int64_t>{2, 2}));
  EXPECT_EQ(z.at("f8").to_double("f8"), (std::vector<double>{1.0, 2.0, 3.0, M_PI}));
  EXPECT_EQ(z.at("i4").dtype, DType::kI4);
  EXPECT_EQ(z.at("i4").to_int("i4"), (std::vector<int64_t>{-7, 0, 2147483647}));
  EXPECT_EQ(z.at("i8").to_int("i8"),
            (std::vector<int64_t>{-(int64_t{1} << 40), 1, int64_t{1} << 62}));
  EXPECT_EQ(z.at("u1").dtype, DType::kU1);
  EXPECT_EQ(z.at("u1").shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(z.at("u1").to_int("u1"), (std::vector<int64_t>{0, 51, 102, 153, 204, 255}));
  EXPECT_EQ(z.at("b1").dtype, DType::kB1);
  EXPECT_EQ(z.at("b1").to_float("b1"), (std::vector<float>{1, 0, 1}));
  EXPECT_EQ(z.at("u").to_strings("u"),
            (std::vector<std::string>{"armchair", "caf\xc3\xa9", "\xf0\x9f\x9b\x8f"}));
  EXPECT_EQ(z.at("u").str_len, 8);
  // 0-d arrays.
  for (const char* k : {"scalar_f4", "scalar_f8", "scalar_i8", "scalar_b1", "scalar_u"}) {
    EXPECT_TRUE(z.at(k).shape.empty()) << k;
    EXPECT_EQ(z.at(k).numel(), 1) << k;
  }
  EXPECT_EQ(z.at("scalar_f4").to_float("x"), (std::vector<float>{0.25f}));
  EXPECT_EQ(z.at("scalar_f8").to_double("x"), (std::vector<double>{-1.5}));
  EXPECT_EQ(z.at("scalar_i8").to_int("x"), (std::vector<int64_t>{42}));
  EXPECT_EQ(z.at("scalar_b1").to_int("x"), (std::vector<int64_t>{1}));
  EXPECT_EQ(z.at("scalar_u").to_string("x"), "MasterBedroom-28057");
  // Empty arrays and 3-D.
  EXPECT_EQ(z.at("empty_f4").shape, (std::vector<int64_t>{0, 3}));
  EXPECT_TRUE(z.at("empty_f4").to_float("x").empty());
  EXPECT_EQ(z.at("empty_1d").shape, (std::vector<int64_t>{0}));
  EXPECT_EQ(z.at("cube").shape, (std::vector<int64_t>{2, 3, 4}));
  EXPECT_EQ(z.at("cube").to_int("x")[23], 23);
}

TEST(Npz, ReadsNumpySavez) {
  expect_all_dtypes(read_npz(fixture("all_dtypes_stored.npz")));
}
TEST(Npz, ReadsNumpySavezCompressed) {
  expect_all_dtypes(read_npz(fixture("all_dtypes_deflated.npz")));
}

TEST(Npz, ReadsPositionalNames) {
  const Npz z = read_npz(fixture("positional.npz"));
  ASSERT_EQ(z.size(), 2u);
  EXPECT_EQ(z.at("arr_0").to_int("a"), (std::vector<int64_t>{0, 1, 2}));
  EXPECT_EQ(z.at("arr_1").to_float("a"), (std::vector<float>{1, 1}));
}

TEST(Npz, TypedViewsRejectWrongDtypes) {
  const Npz z = read_npz(fixture("all_dtypes_stored.npz"));
  EXPECT_INPUT_ERROR(z.at("u").to_float("boxes.npz: u"), "boxes.npz: u: expected a numeric array");
  EXPECT_INPUT_ERROR(z.at("f4").to_int("k"), "k: expected an integer array, got float32");
  EXPECT_INPUT_ERROR(z.at("f4").to_strings("k"), "k: expected a unicode string array");
  EXPECT_INPUT_ERROR(z.at("u").to_string("k"), "expected a single string, got shape (3,)");
  NpyArray bad = z.at("f4");
  bad.data.pop_back();
  EXPECT_INPUT_ERROR(bad.to_float("k"), "does not match shape");
}

Npz sample() {
  Npz z;
  z["a"] = NpyArray::from_float({1.0f, -2.0f, 3.5f, 4.0f, 5.0f, 6.0f}, {2, 3});
  z["b"] = NpyArray::from_double({M_PI}, {});
  z["c"] = NpyArray::from_int64({-1, 0, int64_t{1} << 50}, {3});
  z["d"] = NpyArray::from_uint8(std::vector<uint8_t>(1000, 7), {10, 100, 1});
  z["e"] = NpyArray::from_strings({"x", "caf\xc3\xa9", "\xf0\x9f\x9b\x8f", ""}, {2, 2});
  z["f"] = NpyArray::from_string("MasterBedroom-28057");
  z["g"] = NpyArray::from_float({}, {0, 3});
  return z;
}

void expect_same(const Npz& a, const Npz& b) {
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [k, v] : a) {
    SCOPED_TRACE(k);
    ASSERT_TRUE(b.count(k));
    EXPECT_EQ(v.dtype, b.at(k).dtype);
    EXPECT_EQ(v.shape, b.at(k).shape);
    EXPECT_EQ(v.str_len, b.at(k).str_len);
    EXPECT_EQ(v.data, b.at(k).data);
  }
}

TEST(Npz, RoundTripsEveryLayout) {
  const Npz z = sample();
  for (bool compressed : {false, true}) {
    for (bool zip64 : {false, true}) {
      SCOPED_TRACE(std::to_string(compressed) + std::to_string(zip64));
      const std::string bytes = serialize_npz(z, compressed, zip64);
      expect_same(z, parse_npz(bytes, "mem"));
    }
  }
  EXPECT_EQ(serialize_npz(z), serialize_npz(z)) << "output must be deterministic";
  EXPECT_EQ(sample().at("e").to_strings("e")[1], "caf\xc3\xa9");
  EXPECT_THROW(NpyArray::from_float({1, 2}, {3}), std::invalid_argument);
  EXPECT_INPUT_ERROR(NpyArray::from_strings({"ok", "\xff"}, {2}), "string 1: invalid UTF-8");
}

TEST(Npz, WriteIsAtomicAndReadable) {
  TempDir tmp;
  write_npz(tmp / "x.npz", sample());
  expect_same(sample(), read_npz(tmp / "x.npz"));
  EXPECT_INPUT_ERROR(read_npz(tmp / "missing.npz"), "missing.npz: no such file");
}

TEST(Npz, NumpyReadsWhatWeWrite) {
  if (!testing::have_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy not available";
  TempDir tmp;
  const Npz z = sample();
  write_file_atomic(tmp / "stored.npz", serialize_npz(z, false, false));
  write_file_atomic(tmp / "deflated.npz", serialize_npz(z, true, false));
  write_file_atomic(tmp / "zip64.npz", serialize_npz(z, true, true));
  write_file_atomic(tmp / "one.npy", serialize_npy(z.at("a")));
  const std::string script = R"PY(
import sys, numpy as np
d = sys.argv[0].rsplit('/', 1)[0]
for name in ['stored', 'deflated', 'zip64']:
    z = np.load(d + '/' + name + '.npz')
    assert sorted(z.files) == list('abcdefg'), z.files
    assert z['a'].dtype == np.float32 and z['a'].shape == (2, 3)
    assert z['a'].tolist() == [[1.0, -2.0, 3.5], [4.0, 5.0, 6.0]]
    assert z['b'].dtype == np.float64 and z['b'].shape == () and z['b'] == np.pi
    assert z['c'].dtype == np.int64 and z['c'].tolist() == [-1, 0, 2**50]
    assert z['d'].dtype == np.uint8 and z['d'].shape == (10, 100, 1) and (z['d'] == 7).all()
    assert z['e'].dtype == np.dtype('<U4') and z['e'].tolist() == [['x', 'caf\u00e9'], ['\U0001F6CF', '']]
    assert z['f'].shape == () and str(z['f']) == 'MasterBedroom-28057'
    assert z['g'].shape == (0, 3) and z['g'].dtype == np.float32
a = np.load(d + '/one.npy')
assert a.shape == (2, 3) and a[1, 2] == 6.0
print('ok')
)PY";
  int rc = 0;
  const std::string out = testing::run_python(tmp.path(), script, &rc);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("ok"), std::string::npos) << out;
}

// Every prefix of a valid archive is rejected with an InputError, never a crash.
TEST(Npz, EveryTruncationIsAnInputError) {
  for (const char* name : {"all_dtypes_deflated.npz", "all_dtypes_stored.npz"}) {
    const std::string bytes = read_file(fixture(name));
    for (size_t n = 0; n < bytes.size(); ++n) {
      try {
        parse_npz(std::string_view(bytes).substr(0, n), name);
        ADD_FAILURE() << name << " truncated to " << n << " bytes was accepted";
      } catch (const InputError& e) {
        EXPECT_EQ(std::string(e.what()).rfind(name, 0), 0u) << e.what();
      }
    }
  }
  EXPECT_INPUT_ERROR(parse_npz("", "f.npz"), "f.npz: not a zip archive");
}

// Flipping any single byte either leaves a readable archive (timestamps, padding) or
// gives an InputError; anything else (crash, other exception) fails.
TEST(Npz, EveryByteFlipIsHandled) {
  const std::string bytes = serialize_npz(sample(), true, true);
  size_t rejected = 0;
  for (size_t i = 0; i < bytes.size(); ++i) {
    std::string b = bytes;
    b[i] = static_cast<char>(b[i] ^ 0x5a);
    try {
      parse_npz(b, "f.npz");
    } catch (const InputError&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, bytes.size() / 2);
}

TEST(Npz, DetectsCrcMismatchAndNamesTheEntry) {
  Npz z;
  z["translations"] = NpyArray::from_float({1, 2, 3}, {1, 3});
  std::string b = serialize_npz(z, false);
  const size_t at = b.find("\x93NUMPY") + 130;  // inside the stored array data
  b[at] = static_cast<char>(b[at] ^ 1);
  EXPECT_INPUT_ERROR(parse_npz(b, "boxes.npz"), "boxes.npz: translations.npy: CRC-32 mismatch");
}

TEST(Npz, RejectsCorruptDeflateAndSizes) {
  Npz z;
  z["x"] = NpyArray::from_uint8(std::vector<uint8_t>(5000, 1), {5000});
  const std::string good = serialize_npz(z, true);
  const size_t data = 30 + 5;  // local header + "x.npy"
  std::string b = good;
  b[data] = static_cast<char>(0xff);  // invalid block type
  EXPECT_INPUT_ERROR(parse_npz(b, "f.npz"), "f.npz: x.npy: deflate stream is corrupt");
  // Declared uncompressed size (central directory, offset 24 in the record) made huge.
  b = good;
  const size_t cd = b.rfind("PK\x01\x02");
  b[cd + 24] = b[cd + 25] = b[cd + 26] = 0x7f;
  EXPECT_INPUT_ERROR(parse_npz(b, "f.npz"), "is impossible for");
  // Declared size a little larger than the stream.
  b = good;
  b[cd + 24] = static_cast<char>(b[cd + 24] + 1);
  EXPECT_INPUT_ERROR(parse_npz(b, "f.npz"), "inflated to 5128 bytes, declared 5129");
  // Unknown compression method.
  b = good;
  b[cd + 10] = 12;
  EXPECT_INPUT_ERROR(parse_npz(b, "f.npz"), "unsupported compression method 12");
  // Encrypted flag.
  b = good;
  b[cd + 8] = 1;
  EXPECT_INPUT_ERROR(parse_npz(b, "f.npz"), "encrypted");
  // Central directory offset beyond the file.
  b = good;
  const size_t eocd = b.rfind("PK\x05\x06");
  b[eocd + 19] = 0x7f;
  EXPECT_INPUT_ERROR(parse_npz(b, "f.npz"), "lies outside the file");
}

// Issue 13: a 1.5 MB boxes.npz inflating to a 40000 x 40000 array took 10 s and 1.75 GB.
// The declared sizes are capped (256 MiB per file) before anything is inflated.
TEST(Npz, RejectsAZipBombBeforeInflating) {
  const std::string bomb = testing::zero_bomb_npz({}, "room_layout", {40000, 40000, 1});
  EXPECT_LT(bomb.size(), 2u << 20);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_INPUT_ERROR(parse_npz(bomb, "boxes.npz"),
                     "boxes.npz: room_layout.npy: the arrays inflate to more than the 268435456 "
                     "bytes allowed per file (this entry alone declares 1600000128)");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
}

TEST(Npz, CapCountsEveryEntryOfTheFile) {
  Npz others;
  others["a"] = NpyArray::from_uint8(std::vector<uint8_t>(600000, 1), {600000});
  const std::string b = testing::zero_bomb_npz(others, "z", {500000});
  NpzLimits limits;
  limits.max_total_bytes = 1000000;  // each entry fits, both do not
  EXPECT_INPUT_ERROR(parse_npz(b, "f.npz", limits),
                     "f.npz: z.npy: the arrays inflate to more than the 1000000");
  limits.max_total_bytes = 1200000;
  EXPECT_EQ(parse_npz(b, "f.npz", limits).at("z").data, std::vector<uint8_t>(500000, 0));
}

// The reader's check sees every array's dtype and shape before any array is inflated.
TEST(Npz, ChecksHeadersBeforeInflating) {
  Npz others;
  others["translations"] = NpyArray::from_float({1, 2, 3}, {1, 3});
  const std::string b = testing::zero_bomb_npz(others, "room_layout", {4096, 4096, 1});
  NpzLimits limits;
  std::map<std::string, std::vector<int64_t>> seen;
  limits.check = [&](const Npz& headers) {
    for (const auto& [k, a] : headers) {
      EXPECT_TRUE(a.data.empty()) << k;
      seen[k] = a.shape;
    }
    if (headers.at("room_layout").shape[0] > 1024) throw InputError("room_layout: too large");
  };
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_INPUT_ERROR(parse_npz(b, "boxes.npz", limits), "room_layout: too large");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 0.5);
  EXPECT_EQ(seen["room_layout"], (std::vector<int64_t>{4096, 4096, 1}));
  EXPECT_EQ(seen["translations"], (std::vector<int64_t>{1, 3}));
  // Without the check the same archive is valid: 16 MiB of zeros.
  const Npz z = parse_npz(b, "boxes.npz");
  EXPECT_EQ(z.at("room_layout").data.size(), 4096u * 4096u);
  // A header declaring more data than the entry holds is caught from the header.
  Npz small;
  small["x"] = NpyArray::from_uint8(std::vector<uint8_t>(4, 0), {4});
  std::string s = serialize_npz(small, false);
  s.replace(s.find("(4,)"), 4, "(5,)");
  EXPECT_INPUT_ERROR(parse_npz(s, "f.npz"), "f.npz: x.npy: truncated array data: shape (5,)");
}

TEST(Npz, SkipsNonArrayEntries) {
  Npz z;
  z["k"] = NpyArray::from_float({1}, {1});
  std::string b = serialize_npz(z, false);
  // Rename the only entry to "k.txt" in both headers: not an array, so skipped.
  std::string renamed = b;
  for (size_t p = renamed.find("k.npy"); p != std::string::npos; p = renamed.find("k.npy", p + 1)) {
    renamed.replace(p, 5, "k.txt");
  }
  EXPECT_TRUE(parse_npz(renamed, "f.npz").empty());
}

}  // namespace
}  // namespace cofs
