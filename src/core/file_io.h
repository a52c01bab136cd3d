// Whole-file reads and atomic writes.
//
// Every file cofs writes goes through write_file_atomic (or AtomicDir for a folder):
// the bytes go to a temporary sibling which is renamed over the target only when
// complete, so an interrupted run never leaves a half-written file behind.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace cofs {

namespace fs = std::filesystem;

// Reads a whole file; throws InputError naming the path if it cannot be read.
std::string read_file(const fs::path& path);

// Writes `bytes` to `path` atomically (temp file in the same folder + fsync + rename).
// Creates the parent folder. Throws std::runtime_error naming the path on failure.
void write_file_atomic(const fs::path& path, std::string_view bytes);

// A folder written in one piece: files go into a hidden staging folder beside `target`;
// commit() renames it to `target` (replacing an existing one only if `overwrite`).
// Destroyed without commit(), the staging folder is removed: no partial output.
class AtomicDir {
 public:
  AtomicDir(fs::path target, bool overwrite);
  ~AtomicDir();
  AtomicDir(const AtomicDir&) = delete;
  AtomicDir& operator=(const AtomicDir&) = delete;

  const fs::path& path() const { return staging_; }  // write here
  const fs::path& target() const { return target_; }
  void commit();

 private:
  fs::path target_;
  fs::path staging_;
  bool overwrite_;
  bool committed_ = false;
};

}  // namespace cofs
