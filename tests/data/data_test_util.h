// Helpers shared by the tests of src/data: temporary folders, fixture paths, running
// Debian's python3-numpy (the reference implementation) when it is installed.
#pragma once

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>

#include "core/error.h"

namespace cofs::testing {

namespace fs = std::filesystem;

inline fs::path fixture(const std::string& rel) { return fs::path(COFS_FIXTURES) / "data" / rel; }

// A fresh folder under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("cofs-data-test-" + std::to_string(rd()) + std::to_string(rd()));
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

}  // namespace cofs::testing

// Expects `stmt` to throw cofs::InputError whose message contains `substr`.
#define EXPECT_INPUT_ERROR(stmt, substr)                                                     \
  do {                                                                                       \
    try {                                                                                    \
      stmt;                                                                                  \
      ADD_FAILURE() << "expected InputError containing \"" << (substr) << "\"";             \
    } catch (const ::cofs::InputError& e) {                                                  \
      EXPECT_NE(std::string(e.what()).find(substr), std::string::npos)                       \
          << "message: " << e.what() << "\nexpected to contain: " << (substr);               \
    }                                                                                        \
  } while (0)
