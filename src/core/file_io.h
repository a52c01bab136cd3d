// Whole-file reads and atomic writes.
//
// Every file cofs writes goes through write_file_atomic (or AtomicDir for a folder, or
// FileBatch for a set of files added to a folder):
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

// Writes `bytes` to `path` atomically (temp file ".<name>.tmp-<pid>-<random>" in the same
// folder + fsync + rename). Creates the parent folder. Throws std::runtime_error naming
// the path on failure. After a successful write, removes stale temporaries of `path`.
void write_file_atomic(const fs::path& path, std::string_view bytes);

// Removes the leftover temporaries of interrupted writes of `path` (files ".<name>.tmp-*",
// staging folders ".<name>.partial-*") whose writer is no longer alive (or whose name
// holds no pid). Best effort, never throws. Every successful write_file_atomic,
// AtomicDir::commit and FileBatch::commit calls it for its target.
void remove_stale_temporaries(const fs::path& path);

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

// Files written into one folder all or nothing (a batch of generated layouts): each file
// is written into a hidden staging folder beside `folder`, ".<name>.partial-<pid>-<n>";
// commit() moves them into `folder` (created if needed, other files in it are left alone)
// and, if a move fails, removes the ones it moved and puts back the files they replaced,
// so a failure leaves the folder as it was. A destination that is not a regular file (a
// folder in the way) is an InputError before anything moves.
// Destroyed without commit(), the staging folder is removed. The constructor creates the
// staging folder, so an unwritable `folder` is an InputError before any work is done.
class FileBatch {
 public:
  explicit FileBatch(fs::path folder);
  ~FileBatch();
  FileBatch(const FileBatch&) = delete;
  FileBatch& operator=(const FileBatch&) = delete;

  // Where to write the file `name` (a plain name, no folders) of the batch.
  fs::path stage(const std::string& name);
  const fs::path& folder() const { return folder_; }
  // Moves the staged files into the folder; returns their final paths.
  std::vector<fs::path> commit();

 private:
  fs::path folder_;
  fs::path staging_;
  std::vector<std::string> names_;
  bool committed_ = false;
};

}  // namespace cofs
