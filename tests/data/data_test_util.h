// Helpers shared by the tests of src/data: temporary folders, fixture paths, running
// Debian's python3-numpy (the reference implementation) when it is installed.
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include <zlib.h>

#include "core/error.h"
#include "data/npz.h"

namespace cofs::testing {

namespace fs = std::filesystem;

inline fs::path fixture(const std::string& rel) {
  return fs::path(COFS_FIXTURES) / "data" / rel;
}

// A fresh folder under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() /
            ("cofs-data-test-" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& s) const { return path_ / s; }

 private:
  fs::path path_;
};

inline bool have_numpy() {
  static const bool ok = fs::exists("/usr/bin/python3") &&
                         std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
  return ok;
}

// Runs a python script (written to a file in `dir`) with /usr/bin/python3; returns its
// stdout, and the exit status through `rc`.
inline std::string run_python(const fs::path& dir, const std::string& script, int* rc) {
  const fs::path py = dir / "check.py";
  {
    FILE* f = std::fopen(py.c_str(), "w");
    std::fputs(script.c_str(), f);
    std::fclose(f);
  }
  const std::string cmd = "/usr/bin/python3 " + py.string() + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = pclose(p);
  *rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

// A zip bomb: an .npz whose entry `key` is a |u1 array of `shape` holding zeros, deflated
// to ~1/1000 of its size (a 1.6 GB array in 1.5 MB), after `others` (stored). Built
// from one deflated 1 MiB chunk of zeros repeated (each chunk ends with a full flush,
// so the copies form one valid stream), so it costs no time to make. A valid archive:
// reading it whole gives the zeros.
inline std::string zero_bomb_npz(const Npz& others, const std::string& key,
                                 const std::vector<int64_t>& shape) {
  uint64_t numel = 1;
  for (int64_t d : shape) numel *= static_cast<uint64_t>(d);
  std::string dict =
      "{'descr': '|u1', 'fortran_order': False, 'shape': " + shape_str(shape) + ", }";
  dict.append(118 - dict.size() - 1, ' ');
  dict += '\n';
  std::string npy_head = std::string("\x93NUMPY\x01\x00", 8);
  npy_head += static_cast<char>(dict.size() & 0xff);
  npy_head += static_cast<char>(dict.size() >> 8);
  npy_head += dict;
  const uint64_t usize = npy_head.size() + numel;

  z_stream zs{};
  deflateInit2(&zs, 9, Z_DEFLATED, -MAX_WBITS, 9, Z_DEFAULT_STRATEGY);
  auto deflate_part = [&](const std::string& in, int flush) {
    std::string out(in.size() + 1024, '\0');
    zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(in.data()));
    zs.avail_in = static_cast<uInt>(in.size());
    zs.next_out = reinterpret_cast<Bytef*>(&out[0]);
    zs.avail_out = static_cast<uInt>(out.size());
    deflate(&zs, flush);
    out.resize(out.size() - zs.avail_out);
    return out;
  };
  auto crc_of = [](const std::string& b) {
    return crc32(0L, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size()));
  };
  const uint64_t chunk = uint64_t{1} << 20;
  const std::string zeros(static_cast<size_t>(chunk), '\0'),
      rest(static_cast<size_t>(numel % chunk), '\0');
  std::string stream = deflate_part(npy_head, Z_FULL_FLUSH);
  const std::string zeros_chunk = deflate_part(zeros, Z_FULL_FLUSH);
  uLong crc = crc_of(npy_head);
  for (uint64_t done = chunk; done <= numel; done += chunk) {
    stream += zeros_chunk;
    crc = crc32_combine(crc, crc_of(zeros), static_cast<z_off_t>(chunk));
  }
  stream += deflate_part(rest, Z_FINISH);
  crc = crc32_combine(crc, crc_of(rest), static_cast<z_off_t>(rest.size()));
  deflateEnd(&zs);

  struct Entry {
    std::string name, payload;
    uint16_t method;
    uint32_t crc;
    uint64_t usize, offset;
  };
  std::vector<Entry> entries;
  for (const auto& [k, a] : others) {
    const std::string npy = serialize_npy(a);
    entries.push_back({k + ".npy", npy, 0, static_cast<uint32_t>(crc_of(npy)), npy.size(), 0});
  }
  entries.push_back({key + ".npy", stream, 8, static_cast<uint32_t>(crc), usize, 0});
  auto put = [](std::string& s, uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) s += static_cast<char>((v >> (8 * i)) & 0xff);
  };
  std::string zip;
  for (auto& e : entries) {
    e.offset = zip.size();
    put(zip, 0x04034b50, 4);
    put(zip, 20, 2);
    put(zip, 0, 2);
    put(zip, e.method, 2);
    put(zip, 0, 4);
    put(zip, e.crc, 4);
    put(zip, e.payload.size(), 4);
    put(zip, e.usize, 4);
    put(zip, e.name.size(), 2);
    put(zip, 0, 2);
    zip += e.name + e.payload;
  }
  const uint64_t cd = zip.size();
  for (const auto& e : entries) {
    put(zip, 0x02014b50, 4);
    put(zip, 20, 2);
    put(zip, 20, 2);
    put(zip, 0, 2);
    put(zip, e.method, 2);
    put(zip, 0, 4);
    put(zip, e.crc, 4);
    put(zip, e.payload.size(), 4);
    put(zip, e.usize, 4);
    put(zip, e.name.size(), 2);
    put(zip, 0, 6);
    put(zip, 0, 2);
    put(zip, 0, 4);
    put(zip, e.offset, 4);
    zip += e.name;
  }
  const uint64_t cd_size = zip.size() - cd;
  put(zip, 0x06054b50, 4);
  put(zip, 0, 4);
  put(zip, entries.size(), 2);
  put(zip, entries.size(), 2);
  put(zip, cd_size, 4);
  put(zip, cd, 4);
  put(zip, 0, 2);
  return zip;
}

}  // namespace cofs::testing

// Expects `stmt` to throw cofs::InputError whose message contains `substr`.
#define EXPECT_INPUT_ERROR(stmt, substr)                                        \
  do {                                                                          \
    try {                                                                       \
      stmt;                                                                     \
      ADD_FAILURE() << "expected InputError containing \"" << (substr) << "\""; \
    } catch (const ::cofs::InputError& e) {                                     \
      EXPECT_NE(std::string(e.what()).find(substr), std::string::npos)          \
          << "message: " << e.what() << "\nexpected to contain: " << (substr);  \
    }                                                                           \
  } while (0)
