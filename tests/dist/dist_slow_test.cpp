// Data-parallel training with real processes on loopback (the built `cofs train`, c10d
// TCPStore + Gloo): two processes end with the parameters of one process with the same
// global batch; a run resumes with another number of processes; a killed rank makes the
// other stop with an error instead of hanging; SIGINT on one rank stops both at the same
// step with a checkpoint; the FileStore rendezvous works like the TCPStore one.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "model/checkpoint.h"
#include "model/cofs_model.h"
#include "train/batch.h"
#include "train/train_fixtures.h"

extern char** environ;

namespace cofs {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// A child process running `cmd` through sh, its output in `log`.
struct Child {
  pid_t pid = -1;
  fs::path log;
};

Child spawn(const std::string& cmd, const fs::path& log) {
  const std::string full = "exec env " + cmd + " > '" + log.string() + "' 2>&1";
  const char* argv[] = {"sh", "-c", full.c_str(), nullptr};
  Child c;
  c.log = log;
  EXPECT_EQ(posix_spawnp(&c.pid, "sh", nullptr, nullptr, const_cast<char* const*>(argv), environ),
            0);
  return c;
}

// Exit code (128 + signal when killed), or -1 when it outlived `timeout_s` (then killed).
int wait_for(const Child& c, double timeout_s) {
  const auto t0 = Clock::now();
  int status = 0;
  while (true) {
    const pid_t r = waitpid(c.pid, &status, WNOHANG);
    if (r == c.pid) break;
    if (std::chrono::duration<double>(Clock::now() - t0).count() > timeout_s) {
      kill(c.pid, SIGKILL);
      waitpid(c.pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string read_all(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

class DistTrain : public ::testing::Test {
 protected:
  void SetUp() override {
    data_ = test::make_dataset("dist", 24);
    root_ = data_.parent_path();
    TrainConfig c = test::tiny_config(data_);
    c.val_every_steps = 10;
    c.log_every = 5;
    c.checkpoint_every = 5;
    c.lr = 1e-3;
    config_ = root_ / "tiny.yaml";
    std::ofstream(config_) << c.to_yaml();
    port_ = 20000 + static_cast<int>((::getpid() * 131) % 30000);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(root_, ec);
  }
  // `cofs train` of one rank (world 1: no distributed variables).
  std::string train_cmd(const std::string& out, int rank, int world, int64_t steps,
                        const std::string& extra = "", int timeout_s = 60) {
    std::string env = "OMP_NUM_THREADS=1 ";
    if (world > 1) {
      env += "RANK=" + std::to_string(rank) + " WORLD_SIZE=" + std::to_string(world) +
             " MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port_) + " ";
    }
    return env + COFS_BINARY_DIR "/cofs --threads 1 train --config " + config_.string() +
           " --out " + (root_ / out).string() + " --max-steps " + std::to_string(steps) +
           " --dist-timeout " + std::to_string(timeout_s) + " " + extra;
  }
  // Runs `world` ranks to the end; expects every exit code 0.
  void run(const std::string& out, int world, int64_t steps, const std::string& extra = "") {
    std::vector<Child> ranks;
    for (int r = 0; r < world; ++r) {
      ranks.push_back(spawn(train_cmd(out, r, world, steps, extra),
                            root_ / (out + ".rank" + std::to_string(r) + ".log")));
    }
    for (const auto& c : ranks) EXPECT_EQ(wait_for(c, 300), 0) << read_all(c.log);
    ++port_;  // a fresh port for the next rendezvous (the old one may linger in TIME_WAIT)
  }
  // How far two runs' parameters are apart, relative to how far they moved from their
  // common start: ||a - b|| / ||a - start|| over all parameters, or all but the ResNet's
  // (the start rebuilt as Trainer::build_model does, from the seed).
  double relative_gap(const std::string& a, const std::string& b, bool with_boundary_encoder = true,
                      double* worst_abs = nullptr, std::string* where = nullptr) {
    LoadedModel ma = load_checkpoint(root_ / a / "last.pt", torch::kCPU);
    LoadedModel mb = load_checkpoint(root_ / b / "last.pt", torch::kCPU);
    const uint64_t seed = nlohmann::json::parse(ma.meta.train_config)["training"]["seed"];
    torch::manual_seed(seed_mix(seed, 0x1417));
    CofsModel start(ma.meta.config);
    auto pb = mb.model->named_parameters();
    auto p0 = start->named_parameters();
    double gap = 0, moved = 0, worst = 0;
    for (const auto& p : ma.model->named_parameters()) {
      const auto d = p.value() - *pb.find(p.key());
      if (!with_boundary_encoder && p.key().rfind("boundary_encoder.", 0) == 0) continue;
      gap += d.pow(2).sum().item<double>();
      moved += (p.value() - *p0.find(p.key())).pow(2).sum().item<double>();
      const double w = d.abs().max().item<double>();
      if (w > worst && where != nullptr) *where = p.key();
      worst = std::max(worst, w);
    }
    if (worst_abs != nullptr) *worst_abs = worst;
    return std::sqrt(gap / moved);
  }
  int64_t step_of(const std::string& out) {
    return nlohmann::json::parse(
        load_checkpoint(root_ / out / "last.pt", torch::kCPU).meta.train_state)["step"];
  }

  fs::path data_, root_, config_;
  int port_ = 0;
};

// Two processes sum their gradients in another order than one process; AdamW divides
// each gradient by its running RMS, so for the few weights whose gradient is rounding
// noise (convolutions before a BatchNorm: the loss does not depend on their scale) that
// noise becomes steps of +-lr. Hence a tolerance on the whole parameter vector, relative
// to how far training moved it, and not on the worst single weight. Measured after 30
// steps: 5.5e-3 over all parameters, 1.0e-4 without the ResNet (the VM of sessions 12-17);
// 9.3e-3 and 2.5e-3 on session 19's fresh VM (AMD EPYC, OpenBLAS 0.3.21 Haswell kernels),
// for the same code (commit 7a7d811, which passed CI before, and its successors alike):
// the rounding differs with the machine and AdamW amplifies it.
constexpr double kTolerance = 2e-2;
constexpr double kTransformerTolerance = 1e-2;

TEST_F(DistTrain, TwoProcessesEndWithTheParametersOfOne) {
  run("one", 1, 30);
  run("two", 2, 30);
  std::string where;
  double worst = 0;
  const double gap = relative_gap("one", "two", true, &worst, &where);
  const double transformer_gap = relative_gap("one", "two", false);
  EXPECT_LT(gap, kTolerance) << "||one - two|| / ||one - start|| = " << gap << "; worst weight "
                             << where << " by " << worst;
  EXPECT_LT(transformer_gap, kTransformerTolerance);
  std::printf(
      "two processes vs one after 30 steps: relative gap %.2e (%.2e without the ResNet), worst "
      "weight %s by "
      "%.2e\n",
      gap, transformer_gap, where.c_str(), worst);
  // Rank 0 alone wrote the run folder: log rows once each, validation reduced over both.
  const std::string log = read_all(root_ / "two" / "train_log.jsonl");
  const std::string one_log = read_all(root_ / "one" / "train_log.jsonl");
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'),
            std::count(one_log.begin(), one_log.end(), '\n'));
  EXPECT_NE(read_all(root_ / "two.rank0.log").find("2 processes"), std::string::npos);
}

TEST_F(DistTrain, FileStoreRendezvousOnASharedDisk) {
  run("one", 1, 10);
  run("file", 2, 10, "--dist-store file:" + (root_ / "store").string());
  EXPECT_LT(relative_gap("one", "file"), kTolerance);
  EXPECT_LT(relative_gap("one", "file", false), kTransformerTolerance);
}

TEST_F(DistTrain, ResumesWithAnotherNumberOfProcesses) {
  run("one", 1, 30);
  run("two-then-one", 2, 15);
  EXPECT_EQ(step_of("two-then-one"), 15);
  run("two-then-one", 1, 30, "--resume");
  EXPECT_LT(relative_gap("one", "two-then-one"), kTolerance);
  EXPECT_LT(relative_gap("one", "two-then-one", false), kTransformerTolerance);
  run("one-then-two", 1, 15);
  run("one-then-two", 2, 30, "--resume");
  EXPECT_EQ(step_of("one-then-two"), 30);
  EXPECT_LT(relative_gap("one", "one-then-two"), kTolerance);
  EXPECT_LT(relative_gap("one", "one-then-two", false), kTransformerTolerance);
}

TEST_F(DistTrain, AKilledRankEndsTheRunWithAnErrorNotAHang) {
  Child r0 = spawn(train_cmd("killed", 0, 2, 100000, "", 20), root_ / "killed.rank0.log");
  Child r1 = spawn(train_cmd("killed", 1, 2, 100000, "", 20), root_ / "killed.rank1.log");
  // Wait until they train (rank 0 has written a log row), then kill rank 1.
  const auto t0 = Clock::now();
  while (!fs::exists(root_ / "killed" / "train_log.jsonl") &&
         std::chrono::duration<double>(Clock::now() - t0).count() < 120) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(fs::exists(root_ / "killed" / "train_log.jsonl")) << read_all(r0.log);
  kill(r1.pid, SIGKILL);
  EXPECT_EQ(wait_for(r1, 10), 128 + SIGKILL);
  const auto t_kill = Clock::now();
  const int rc = wait_for(r0, 60);
  const double waited = std::chrono::duration<double>(Clock::now() - t_kill).count();
  const std::string out = read_all(r0.log);
  EXPECT_NE(rc, 0) << out;
  EXPECT_NE(rc, -1) << "rank 0 hung after its peer died:\n" << out;
  EXPECT_LT(waited, 30.0);
  EXPECT_NE(out.find("failed on rank 0 of 2"), std::string::npos) << out;
}

TEST_F(DistTrain, SigintOnOneRankStopsBothWithACheckpoint) {
  Child r0 = spawn(train_cmd("stopped", 0, 2, 100000), root_ / "stopped.rank0.log");
  Child r1 = spawn(train_cmd("stopped", 1, 2, 100000), root_ / "stopped.rank1.log");
  const auto t0 = Clock::now();
  while (!fs::exists(root_ / "stopped" / "last.pt") &&
         std::chrono::duration<double>(Clock::now() - t0).count() < 120) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(fs::exists(root_ / "stopped" / "last.pt")) << read_all(r0.log);
  kill(r1.pid, SIGINT);
  EXPECT_EQ(wait_for(r1, 60), 130) << read_all(r1.log);
  EXPECT_EQ(wait_for(r0, 60), 130) << read_all(r0.log);
  EXPECT_NE(read_all(r0.log).find("continue with --resume"), std::string::npos);
  EXPECT_GT(step_of("stopped"), 0);
}

}  // namespace
}  // namespace cofs
