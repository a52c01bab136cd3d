// Atomic writes (src/core/file_io): the error a failed rename reports, the removal of
// temporaries left by interrupted writes, and FileBatch's all-or-nothing folder writes.
#include "core/file_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <set>

#include "core/error.h"
#include "data/data_test_util.h"

namespace cofs {
namespace {

using testing::TempDir;

void touch(const fs::path& p, const std::string& text = "x") {
  std::ofstream(p, std::ios::binary) << text;
}

std::set<std::string> names_in(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
  return out;
}

TEST(WriteFileAtomic, RenameFailureKeepsTheRenameError) {
  TempDir tmp;
  // A non-empty folder where the file should go: rename(2) fails with EISDIR.
  fs::create_directories(tmp / "last.pt");
  touch(tmp / "last.pt" / "inside");
  try {
    write_file_atomic(tmp / "last.pt", "bytes");
    FAIL() << "expected the rename to fail";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("cannot rename into place: "), std::string::npos) << what;
    EXPECT_EQ(what.find("Success"), std::string::npos) << what;
    EXPECT_NE(what.find(std::error_code(EISDIR, std::generic_category()).message()),
              std::string::npos)
        << what;
  }
  EXPECT_EQ(names_in(tmp.path()), (std::set<std::string>{"last.pt"}));  // temporary removed
}

TEST(WriteFileAtomic, RemovesStaleTemporariesOfDeadWriters) {
  TempDir tmp;
  const std::string mine = ".last.pt.tmp-" + std::to_string(::getpid()) + "-5";
  touch(tmp / ".last.pt.tmp-2147483646-17");  // no such process: interrupted write
  touch(tmp / ".last.pt.tmp-old");            // no pid in the name
  touch(tmp / ".last.pt.tmp-1-3");            // pid 1 is alive: maybe still writing
  touch(tmp / mine);                          // this process: maybe another thread
  touch(tmp / ".best.pt.tmp-2147483646-17");  // another target's
  write_file_atomic(tmp / "last.pt", "new");
  EXPECT_EQ(names_in(tmp.path()), (std::set<std::string>{"last.pt", ".last.pt.tmp-1-3", mine,
                                                         ".best.pt.tmp-2147483646-17"}));
  EXPECT_EQ(read_file(tmp / "last.pt"), "new");
}

TEST(FileBatch, CommitMovesEveryFileAndKeepsOthers) {
  TempDir tmp;
  fs::create_directories(tmp / "out");
  touch(tmp / "out" / "old.json");
  FileBatch batch(tmp / "out/");  // a trailing slash names the same folder
  write_file_atomic(batch.stage("a.json"), "a");
  write_file_atomic(batch.stage("b.json"), "b");
  EXPECT_EQ(names_in(tmp / "out"), (std::set<std::string>{"old.json"}));  // nothing before commit
  const auto paths = batch.commit();
  EXPECT_EQ(paths.size(), 2u);
  EXPECT_EQ(names_in(tmp / "out"), (std::set<std::string>{"old.json", "a.json", "b.json"}));
  EXPECT_EQ(names_in(tmp.path()), (std::set<std::string>{"out"}));  // staging folder gone
}

TEST(FileBatch, WithoutCommitLeavesNothing) {
  TempDir tmp;
  {
    FileBatch batch(tmp / "new" / "out");
    write_file_atomic(batch.stage("a.json"), "a");
  }
  EXPECT_FALSE(fs::exists(tmp / "new" / "out"));
  EXPECT_TRUE(names_in(tmp / "new").empty());
}

TEST(FileBatch, UnwritableFolderIsAnInputErrorUpFront) {
  TempDir tmp;
  touch(tmp / "file");
  EXPECT_INPUT_ERROR(FileBatch(tmp / "file"), "exists and is not a folder");
  EXPECT_INPUT_ERROR(FileBatch(tmp / "file" / "out"), "is not a folder");
  if (::geteuid() != 0) {  // root writes anywhere
    fs::create_directories(tmp / "ro");
    fs::permissions(tmp / "ro", fs::perms::owner_read | fs::perms::owner_exec);
    EXPECT_INPUT_ERROR(FileBatch(tmp / "ro" / "out"), "cannot write here");
    fs::permissions(tmp / "ro", fs::perms::owner_all);
  }
}

std::string read_text(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

TEST(FileBatch, AFolderInTheWayFailsBeforeAnythingMoves) {
  TempDir tmp;
  fs::create_directories(tmp / "out" / "b.json" / "blocker");  // b.json cannot be replaced
  touch(tmp / "out" / "a.json", "old a");
  FileBatch batch(tmp / "out");
  write_file_atomic(batch.stage("a.json"), "a");
  write_file_atomic(batch.stage("b.json"), "b");
  EXPECT_INPUT_ERROR(batch.commit(), "b.json: is in the way");
  EXPECT_EQ(names_in(tmp / "out"), (std::set<std::string>{"a.json", "b.json"}));
  EXPECT_EQ(read_text(tmp / "out" / "a.json"), "old a");  // not replaced
  EXPECT_TRUE(fs::exists(tmp / "out" / "b.json" / "blocker"));
}

TEST(FileBatch, ReplacesOldFilesAndLeavesNoBackups) {
  TempDir tmp;
  fs::create_directories(tmp / "out");
  touch(tmp / "out" / "a.json", "old a");
  FileBatch batch(tmp / "out");
  write_file_atomic(batch.stage("a.json"), "new a");
  write_file_atomic(batch.stage("b.json"), "b");
  batch.commit();
  EXPECT_EQ(read_text(tmp / "out" / "a.json"), "new a");
  EXPECT_EQ(names_in(tmp.path()), (std::set<std::string>{"out"}));  // no staging, no backup folder
}

}  // namespace
}  // namespace cofs
