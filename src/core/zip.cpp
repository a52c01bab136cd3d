// Zip directory reading and CRC checks (see zip.h).
#include "core/zip.h"

#include <zlib.h>

#include <cstdio>
#include <stdexcept>

#include "core/error.h"

namespace cofs {

namespace {

constexpr uint32_t kSigLocal = 0x04034b50;
constexpr uint32_t kSigCentral = 0x02014b50;
constexpr uint32_t kSigEnd = 0x06054b50;
constexpr uint32_t kSigEnd64 = 0x06064b50;
constexpr uint32_t kSigEnd64Locator = 0x07064b50;
// verify_zip_crcs inflates deflated entries whole; larger ones are refused.
constexpr uint64_t kMaxDeflatedBytes = uint64_t{256} << 20;

uint16_t get16(const uint8_t* p) {
  return static_cast<uint16_t>(p[0] | (p[1] << 8));
}
uint32_t get32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
         (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
}
uint64_t get64(const uint8_t* p) {
  return get32(p) | (static_cast<uint64_t>(get32(p + 4)) << 32);
}

struct Bytes {
  const uint8_t* p;
  uint64_t n;
  bool has(uint64_t off, uint64_t len) const { return off <= n && len <= n - off; }
};

}  // namespace

uint32_t crc32_of(const void* data, size_t n) {
  return static_cast<uint32_t>(crc32_z(0L, static_cast<const Bytef*>(data), n));
}

ZipDirectory read_zip_directory(std::string_view bytes, const std::string& where) {
  const Bytes f{reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()};
  if (f.n < 22) throw_input_error(where, "not a zip archive (" + std::to_string(f.n) + " bytes)");
  // End of central directory: the last signature whose comment fits in the file.
  uint64_t eocd = f.n;
  const uint64_t lowest = f.n >= 22 + 0xffff ? f.n - 22 - 0xffff : 0;
  for (uint64_t i = f.n - 22 + 1; i-- > lowest;) {
    if (get32(f.p + i) == kSigEnd && i + 22 + get16(f.p + i + 20) <= f.n) {
      eocd = i;
      break;
    }
  }
  if (eocd == f.n) {
    throw_input_error(where, "not a zip archive or truncated (no end of central directory)");
  }
  const uint8_t* e = f.p + eocd;
  if (get16(e + 4) != 0 && get16(e + 4) != 0xffff)
    throw_input_error(where, "multi-disk zip archives are not supported");
  uint64_t n_entries = get16(e + 10);
  uint64_t cd_size = get32(e + 12);
  uint64_t cd_off = get32(e + 16);
  uint64_t cd_limit = eocd;  // the central directory must end before this
  if (eocd >= 20 && get32(f.p + eocd - 20) == kSigEnd64Locator) {
    const uint64_t z64 = get64(f.p + eocd - 20 + 8);
    if (!f.has(z64, 56) || z64 + 56 > eocd - 20 || get32(f.p + z64) != kSigEnd64) {
      throw_input_error(where, "corrupt ZIP64 end of central directory");
    }
    n_entries = get64(f.p + z64 + 32);
    cd_size = get64(f.p + z64 + 40);
    cd_off = get64(f.p + z64 + 48);
    cd_limit = z64;
  }
  if (cd_off > cd_limit || cd_size > cd_limit - cd_off) {
    throw_input_error(where, "corrupt zip archive (central directory at " + std::to_string(cd_off) +
                                 "+" + std::to_string(cd_size) + " lies outside the file)");
  }
  if (n_entries > cd_size / 46) {
    throw_input_error(where, "corrupt zip archive (" + std::to_string(n_entries) +
                                 " entries cannot fit a central directory of " +
                                 std::to_string(cd_size) + " bytes)");
  }
  ZipDirectory out;
  out.cd_offset = cd_off;
  uint64_t pos = cd_off;
  const uint64_t cd_end = cd_off + cd_size;
  for (uint64_t k = 0; k < n_entries; ++k) {
    const std::string entry_no = "zip entry " + std::to_string(k);
    if (pos > cd_end || cd_end - pos < 46 || get32(f.p + pos) != kSigCentral) {
      throw_input_error(where, entry_no + ": corrupt central directory record");
    }
    const uint8_t* c = f.p + pos;
    const uint16_t flags = get16(c + 8);
    const uint16_t method = get16(c + 10);
    const uint32_t crc = get32(c + 16);
    uint64_t csize = get32(c + 20);
    uint64_t usize = get32(c + 24);
    const uint16_t name_len = get16(c + 28), extra_len = get16(c + 30), comment_len = get16(c + 32);
    uint64_t local = get32(c + 42);
    if (cd_end - pos - 46 < uint64_t{name_len} + extra_len + comment_len) {
      throw_input_error(where, entry_no + ": central directory record is truncated");
    }
    const std::string name(reinterpret_cast<const char*>(c + 46), name_len);
    const std::string ewhere = where + ": " + name;
    // ZIP64 extended information: the 64-bit values of the fields saturated at 0xFFFFFFFF.
    const uint8_t* x = c + 46 + name_len;
    for (uint32_t xo = 0; xo + 4 <= extra_len;) {
      const uint16_t tag = get16(x + xo), len = get16(x + xo + 2);
      if (xo + 4 + len > extra_len) throw_input_error(ewhere, "corrupt extra field");
      if (tag == 0x0001) {
        const uint8_t* z = x + xo + 4;
        uint32_t zo = 0;
        auto take = [&](uint64_t& field) {
          if (field != 0xffffffffu) return;
          if (zo + 8 > len) throw_input_error(ewhere, "ZIP64 extra field is too short");
          field = get64(z + zo);
          zo += 8;
        };
        take(usize);
        take(csize);
        take(local);
      }
      xo += 4 + uint32_t{len};
    }
    pos += 46 + uint64_t{name_len} + extra_len + comment_len;
    out.entries.push_back({name, flags, method, crc, csize, usize, local});
  }

  return out;
}

uint64_t zip_entry_data_offset(std::string_view bytes, const ZipDirectory& dir, const ZipEntry& e,
                               const std::string& where) {
  const Bytes f{reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()};
  const uint64_t local = e.local_offset;
  if (!f.has(local, 30) || get32(f.p + local) != kSigLocal) {
    throw_input_error(where, "corrupt local header (offset " + std::to_string(local) + ")");
  }
  const uint64_t data = local + 30 + get16(f.p + local + 26) + get16(f.p + local + 28);
  if (!f.has(data, e.compressed_size) || data + e.compressed_size > dir.cd_offset) {
    throw_input_error(where, "truncated entry data (" + std::to_string(e.compressed_size) +
                                 " bytes at offset " + std::to_string(data) + ", file has " +
                                 std::to_string(f.n) + ")");
  }
  return data;
}

void verify_zip_crcs(std::string_view bytes, const std::string& where) {
  const ZipDirectory dir = read_zip_directory(bytes, where);
  std::vector<uint8_t> inflated;
  for (const ZipEntry& e : dir.entries) {
    const std::string ewhere = where + ": " + e.name;
    if (e.flags & 1) throw_input_error(ewhere, "encrypted entries are not supported");
    const uint64_t data = zip_entry_data_offset(bytes, dir, e, ewhere);
    const auto* src = reinterpret_cast<const uint8_t*>(bytes.data()) + data;
    uint32_t actual = 0;
    if (e.method == 0) {
      if (e.compressed_size != e.size) throw_input_error(ewhere, "stored entry sizes differ");
      actual = crc32_of(src, static_cast<size_t>(e.size));
    } else if (e.method == 8) {
      // Deflate expands at most ~1032:1; and what is deflated here is small (code, debug
      // info), so bounding it keeps a corrupt size from a huge allocation.
      if (e.size > e.compressed_size * 1032 + 1024 || e.size > kMaxDeflatedBytes) {
        throw_input_error(ewhere, "implausible declared size " + std::to_string(e.size));
      }
      inflated.assign(static_cast<size_t>(e.size) + 1, 0);
      z_stream zs{};
      if (inflateInit2(&zs, -MAX_WBITS) != Z_OK)
        throw std::runtime_error(ewhere + ": inflateInit2 failed");
      zs.next_in = const_cast<Bytef*>(src);
      zs.avail_in = static_cast<uInt>(e.compressed_size);
      zs.next_out = inflated.data();
      zs.avail_out = static_cast<uInt>(inflated.size());
      const int rc = inflate(&zs, Z_FINISH);
      const uint64_t produced = zs.total_out;
      inflateEnd(&zs);
      if (rc != Z_STREAM_END || produced != e.size) {
        throw_input_error(ewhere, "deflate stream is corrupt or does not match its declared size");
      }
      actual = crc32_of(inflated.data(), static_cast<size_t>(e.size));
    } else {
      throw_input_error(ewhere, "unsupported compression method " + std::to_string(e.method));
    }
    if (actual != e.crc) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "CRC-32 mismatch (stored %08x, computed %08x)", e.crc, actual);
      throw_input_error(ewhere, buf);
    }
  }
}

}  // namespace cofs
