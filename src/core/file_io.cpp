#include "core/file_io.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>

#include "core/error.h"

namespace cofs {

namespace {

// "<pid>-<random>": temporary names hold the writer's pid so that leftovers of dead
// writers can be told apart from writes in progress (see remove_stale_temporaries).
std::string unique_suffix() {
  static thread_local std::mt19937_64 rng{std::random_device{}()};
  return std::to_string(::getpid()) + "-" + std::to_string(rng() % 1000000007ULL);
}

// True unless `suffix` (what follows ".tmp-" in a temporary's name) starts with the pid
// of a live process: us, or another writer. Names without a pid are leftovers of an older naming
// scheme.
bool writer_is_gone(const std::string& suffix) {
  size_t digits = 0;
  while (digits < suffix.size() && digits < 10 &&
         std::isdigit(static_cast<unsigned char>(suffix[digits]))) {
    ++digits;
  }
  if (digits == 0 || (digits < suffix.size() && suffix[digits] != '-')) return true;
  const long pid = std::stol(suffix.substr(0, digits));
  if (pid <= 0 || pid > std::numeric_limits<pid_t>::max()) return true;
  if (pid == ::getpid()) return false;  // another thread of ours may be writing it now
  return ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH;
}

// The folder a target's temporaries live in, and the target's name ("out/" -> "out").
fs::path parent_of(const fs::path& target) {
  const fs::path t = target.has_filename() ? target : target.parent_path();
  return t.has_parent_path() ? t.parent_path() : fs::path(".");
}
std::string name_of(const fs::path& target) {
  return (target.has_filename() ? target : target.parent_path()).filename().string();
}

}  // namespace

void remove_stale_temporaries(const fs::path& path) {
  const std::string name = name_of(path);
  const std::string file_prefix = "." + name + ".tmp-", dir_prefix = "." + name + ".partial-";
  auto stale = [](const std::string& entry, const std::string& prefix) {
    return entry.size() > prefix.size() && entry.compare(0, prefix.size(), prefix) == 0 &&
           writer_is_gone(entry.substr(prefix.size()));
  };
  std::error_code ec;
  std::vector<fs::path> found;
  for (fs::directory_iterator it(parent_of(path), ec), end; !ec && it != end; it.increment(ec)) {
    const std::string entry = it->path().filename().string();
    if (stale(entry, file_prefix) || stale(entry, dir_prefix)) found.push_back(it->path());
  }
  for (const auto& p : found) fs::remove_all(p, ec);  // best effort: a leftover is no error
}

std::string read_file(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw_input_error(path.string(), "no such file");
  if (fs::is_directory(path, ec)) throw_input_error(path.string(), "is a folder, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw_input_error(path.string(), std::string("cannot open: ") + std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw_input_error(path.string(), "read error");
  return std::move(ss).str();
}

void write_file_atomic(const fs::path& path, std::string_view bytes) {
  const fs::path parent = parent_of(path);
  std::error_code ec;
  fs::create_directories(parent, ec);
  const fs::path tmp = parent / ("." + name_of(path) + ".tmp-" + unique_suffix());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    throw std::runtime_error(path.string() + ": cannot create: " + std::strerror(errno));
  }
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = std::strerror(errno);
      ::close(fd);
      fs::remove(tmp, ec);
      throw std::runtime_error(path.string() + ": write failed: " + why);
    }
    done += static_cast<size_t>(n);
  }
  // A full disk can show first at fsync or close (delayed allocation, NFS).
  const bool synced = ::fsync(fd) == 0;
  const int sync_errno = errno;
  if (::close(fd) != 0 || !synced) {
    const std::string why = std::strerror(synced ? errno : sync_errno);
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": write failed: " + why);
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;  // keep the rename's error, not the cleanup's
    fs::remove(tmp, ignored);
    throw std::runtime_error(path.string() + ": cannot rename into place: " + ec.message());
  }
  remove_stale_temporaries(path);
}

AtomicDir::AtomicDir(fs::path target, bool overwrite)
    : target_(std::move(target)), overwrite_(overwrite) {
  std::error_code ec;
  if (fs::exists(target_, ec) && !overwrite_) {
    throw InputError(target_.string() + ": already exists (pass --overwrite to replace it)");
  }
  const fs::path parent = parent_of(target_);
  fs::create_directories(parent, ec);
  staging_ = parent / ("." + name_of(target_) + ".partial-" + unique_suffix());
  fs::create_directories(staging_);
}

AtomicDir::~AtomicDir() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
}

void AtomicDir::commit() {
  std::error_code ec;
  if (fs::exists(target_, ec)) {
    if (!overwrite_) throw InputError(target_.string() + ": already exists");
    fs::remove_all(target_, ec);
  }
  fs::rename(staging_, target_, ec);
  if (ec) throw std::runtime_error(target_.string() + ": cannot move into place: " + ec.message());
  committed_ = true;
  remove_stale_temporaries(target_);
}

FileBatch::FileBatch(fs::path folder) : folder_(std::move(folder)) {
  std::error_code ec;
  if (fs::exists(folder_, ec) && !fs::is_directory(folder_, ec)) {
    throw_input_error(folder_.string(), "exists and is not a folder");
  }
  const fs::path parent = parent_of(folder_);
  for (fs::path p = parent; !p.empty(); p = p.parent_path()) {  // a file in the way
    if (fs::exists(p, ec)) {
      if (!fs::is_directory(p, ec))
        throw_input_error(folder_.string(), p.string() + " is not a folder");
      break;
    }
    if (p == p.parent_path()) break;
  }
  staging_ = parent / ("." + name_of(folder_) + ".partial-" + unique_suffix());
  fs::create_directories(staging_, ec);
  if (ec) throw_input_error(folder_.string(), "cannot write here (" + ec.message() + ")");
}

FileBatch::~FileBatch() {
  std::error_code ec;
  fs::remove_all(staging_, ec);
}

fs::path FileBatch::stage(const std::string& name) {
  if (committed_) throw std::logic_error("FileBatch::stage after commit");
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..") {
    throw std::invalid_argument("FileBatch: not a plain file name: '" + name + "'");
  }
  names_.push_back(name);
  return staging_ / name;
}

std::vector<fs::path> FileBatch::commit() {
  if (committed_) throw std::logic_error("FileBatch::commit twice");
  std::error_code ec;
  fs::create_directories(folder_, ec);
  if (ec) throw_input_error(folder_.string(), "cannot create the folder (" + ec.message() + ")");
  std::vector<std::string> written;
  for (const auto& name : names_) {
    if (!fs::exists(staging_ / name, ec)) continue;  // staged but not written: nothing to move
    const fs::path dest = folder_ / name;
    if (fs::exists(fs::symlink_status(dest, ec)) &&
        !fs::is_regular_file(fs::symlink_status(dest, ec))) {
      throw_input_error(dest.string(), "is in the way (not a regular file); nothing was written");
    }
    written.push_back(name);
  }
  // Files the batch replaces are first moved aside into `backup`, so that a failed move
  // puts the folder back exactly as it was. Its name is not a temporary's: were the
  // process killed between the two renames, the old file stays there, never cleaned away.
  const fs::path backup =
      parent_of(folder_) / ("." + name_of(folder_) + ".replaced-" + unique_suffix());
  struct Move {
    fs::path dest;
    bool replaced = false;
  };
  std::vector<Move> moved;
  auto undo = [&] {
    std::error_code ig;
    for (auto it = moved.rbegin(); it != moved.rend(); ++it) {
      fs::remove(it->dest, ig);
      if (it->replaced) fs::rename(backup / it->dest.filename(), it->dest, ig);
    }
    fs::remove_all(backup, ig);
  };
  for (const auto& name : written) {
    Move m{folder_ / name, false};
    if (fs::exists(m.dest, ec)) {
      fs::create_directories(backup, ec);
      if (!ec) fs::rename(m.dest, backup / name, ec);
      if (ec) {
        const std::string why = ec.message();
        undo();
        throw std::runtime_error(m.dest.string() + ": cannot move the old file aside: " + why);
      }
      m.replaced = true;
    }
    fs::rename(staging_ / name, m.dest, ec);
    if (ec) {
      const std::string why = ec.message();
      moved.push_back(m);  // so that undo() restores its old file
      undo();
      throw std::runtime_error(m.dest.string() + ": cannot move into place: " + why);
    }
    moved.push_back(m);
  }
  committed_ = true;
  fs::remove_all(backup, ec);
  fs::remove_all(staging_, ec);
  remove_stale_temporaries(folder_);
  std::vector<fs::path> paths;
  for (const auto& m : moved) paths.push_back(m.dest);
  return paths;
}

}  // namespace cofs
