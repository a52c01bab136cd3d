// Reading the directory of a zip archive (.npz arrays, torch checkpoints), trusting
// nothing: every offset and size read from the file is checked against the bytes present
// before it is used. The central directory is authoritative; local headers are only used
// to find where an entry's data starts. ZIP64 is supported; multi-disk archives are not.
// Inflating array data is the caller's business (data/npz.cpp, with its limits); this
// unit also verifies the CRC-32 of every entry of a (torch checkpoint) archive.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace cofs {

struct ZipEntry {
  std::string name;
  uint16_t flags = 0;   // bit 0: encrypted
  uint16_t method = 0;  // 0 stored, 8 deflate
  uint32_t crc = 0;     // CRC-32 of the uncompressed bytes
  uint64_t compressed_size = 0;
  uint64_t size = 0;          // uncompressed
  uint64_t local_offset = 0;  // of the local header
};

struct ZipDirectory {
  std::vector<ZipEntry> entries;  // in central directory order
  uint64_t cd_offset = 0;         // entry data must end before the central directory
};

// Throws InputError("<where>: ...") for anything that is not a well-formed directory.
ZipDirectory read_zip_directory(std::string_view bytes, const std::string& where);

// Offset of the entry's data, after checking its local header and that its
// compressed_size bytes lie before the central directory. `where` names the entry.
uint64_t zip_entry_data_offset(std::string_view bytes, const ZipDirectory& dir, const ZipEntry& e,
                               const std::string& where);

uint32_t crc32_of(const void* data, size_t n);

// Verifies the CRC-32 of every entry (stored, or deflated up to 256 MiB): what LibTorch
// writes into a checkpoint and does not check when reading it. InputError naming the
// first bad entry.
void verify_zip_crcs(std::string_view bytes, const std::string& where);

}  // namespace cofs
