// The pieces of distributed training that need no second process: the launch
// environment (torchrun and Slurm variables), the Slurm node-list parser, how a batch's
// rows are shared out, the epoch order every rank computes alike, and a single-process
// Communicator doing nothing.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <map>
#include <set>

#include "core/error.h"
#include "dist/communicator.h"
#include "dist/launch_env.h"
#include "train/data_order.h"

namespace cofs {
namespace {

LaunchEnv env_of(const std::map<std::string, std::string>& vars) {
  return launch_env_from([&](const char* name) -> const char* {
    auto it = vars.find(name);
    return it == vars.end() ? nullptr : it->second.c_str();
  });
}

TEST(LaunchEnv, NoVariablesIsOneProcess) {
  const LaunchEnv e = env_of({});
  EXPECT_FALSE(e.distributed());
  EXPECT_EQ(e.rank, 0);
  EXPECT_EQ(e.world_size, 1);
  EXPECT_EQ(e.source, "single");
}

TEST(LaunchEnv, TorchrunVariables) {
  const LaunchEnv e = env_of({{"RANK", "3"},
                              {"WORLD_SIZE", "4"},
                              {"LOCAL_RANK", "1"},
                              {"MASTER_ADDR", "10.0.0.7"},
                              {"MASTER_PORT", "29611"}});
  EXPECT_TRUE(e.distributed());
  EXPECT_EQ(e.rank, 3);
  EXPECT_EQ(e.world_size, 4);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.master_addr, "10.0.0.7");
  EXPECT_EQ(e.master_port, 29611);
  EXPECT_EQ(e.source, "torchrun");
}

TEST(LaunchEnv, SlurmVariablesTakeTheMasterFromTheNodeList) {
  const LaunchEnv e = env_of({{"SLURM_PROCID", "5"},
                              {"SLURM_NTASKS", "8"},
                              {"SLURM_LOCALID", "1"},
                              {"SLURM_JOB_NODELIST", "gpu[007-010],cpu3"}});
  EXPECT_EQ(e.source, "slurm");
  EXPECT_EQ(e.rank, 5);
  EXPECT_EQ(e.world_size, 8);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.master_addr, "gpu007");
  EXPECT_EQ(e.master_port, 29500);
  // MASTER_ADDR / MASTER_PORT win over the node list.
  const LaunchEnv o = env_of({{"SLURM_PROCID", "0"},
                              {"SLURM_NTASKS", "2"},
                              {"SLURM_NODELIST", "n[1-2]"},
                              {"MASTER_ADDR", "head"},
                              {"MASTER_PORT", "4000"}});
  EXPECT_EQ(o.master_addr, "head");
  EXPECT_EQ(o.master_port, 4000);
}

TEST(LaunchEnv, MalformedVariablesNameTheVariable) {
  auto message = [](const std::map<std::string, std::string>& vars) {
    try {
      env_of(vars);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message({{"WORLD_SIZE", "two"}, {"RANK", "0"}}).find("WORLD_SIZE='two'"),
            std::string::npos);
  EXPECT_NE(
      message({{"WORLD_SIZE", "2"}, {"RANK", "2"}}).find("RANK='2' is not an integer in [0, 1]"),
      std::string::npos);
  EXPECT_NE(message({{"WORLD_SIZE", "2"}}).find("RANK is not"), std::string::npos);
  EXPECT_NE(message({{"WORLD_SIZE", "2"}, {"RANK", "1"}, {"MASTER_PORT", "70000"}})
                .find("MASTER_PORT='70000'"),
            std::string::npos);
  EXPECT_NE(message({{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "2"}, {"SLURM_JOB_NODELIST", "n[1-"}})
                .find("Slurm node list 'n[1-' is malformed"),
            std::string::npos);
}

TEST(LaunchEnv, FirstSlurmHost) {
  EXPECT_EQ(first_slurm_host("node01"), "node01");
  EXPECT_EQ(first_slurm_host("a1,b2"), "a1");
  EXPECT_EQ(first_slurm_host("node[03-05,9],gpu1"), "node03");
  EXPECT_EQ(first_slurm_host("gpu-[12,14]"), "gpu-12");
  EXPECT_EQ(first_slurm_host("r[1-2]-n[3-4],x"), "r1-n3");
  for (const char* bad : {"", "[1-2]", "n]1", "n[x-2]", "n[1-2"}) {
    EXPECT_THROW(first_slurm_host(bad), InputError) << bad;
  }
}

TEST(ShardRange, ContiguousBalancedAndComplete) {
  for (int64_t n : {1, 7, 32, 33}) {
    for (int world : {1, 2, 3, 8}) {
      if (n < world) continue;
      int64_t next = 0;
      for (int r = 0; r < world; ++r) {
        const auto [a, b] = shard_range(n, r, world);
        EXPECT_EQ(a, next);
        EXPECT_GE(b - a, n / world);
        EXPECT_LE(b - a, n / world + 1);
        next = b;
      }
      EXPECT_EQ(next, n);
    }
  }
}

TEST(EpochOrder, EveryEpochVisitsEveryRoomOnceInBucketedBatches) {
  std::vector<int> counts;
  for (int i = 0; i < 100; ++i) counts.push_back(1 + (i * 37) % 13);
  EpochOrder order(counts, 8, 5);
  ASSERT_EQ(order.steps_per_epoch(), 13);
  for (int64_t epoch = 0; epoch < 2; ++epoch) {
    std::multiset<int64_t> seen;
    for (int64_t s = 0; s < order.steps_per_epoch(); ++s) {
      const auto b = order.batch(epoch * order.steps_per_epoch() + s);
      EXPECT_LE(b.size(), 8u);
      seen.insert(b.begin(), b.end());
    }
    EXPECT_EQ(seen.size(), 100u);
    EXPECT_EQ(std::set<int64_t>(seen.begin(), seen.end()).size(), 100u);
  }
  // Deterministic by seed, different across epochs and seeds; random access equals in order.
  EpochOrder again(counts, 8, 5), other(counts, 8, 6);
  EXPECT_EQ(again.batch(20), order.batch(20));
  EXPECT_EQ(again.batch(3), order.batch(3));
  EXPECT_NE(order.batch(0), order.batch(13));
  EXPECT_NE(other.batch(0), order.batch(0));
}

TEST(Communicator, SingleProcessIsANoOp) {
  Communicator c;
  EXPECT_EQ(c.rank(), 0);
  EXPECT_EQ(c.world_size(), 1);
  EXPECT_FALSE(c.distributed());
  auto t = torch::arange(4, torch::kFloat);
  c.all_reduce_sum({t});
  c.broadcast({t});
  double v[2] = {1.5, 2};
  c.all_reduce_sum(v, 2);
  EXPECT_TRUE(torch::equal(t, torch::arange(4, torch::kFloat)));
  EXPECT_EQ(v[0], 1.5);
  EXPECT_TRUE(c.any(true));
  EXPECT_FALSE(c.any(false));
  c.barrier();
}

TEST(DistOptions, BadStoreOrTimeoutIsAnInputError) {
  DistOptions o;
  EXPECT_NO_THROW(o.validate());
  o.store = "redis://x";
  EXPECT_THROW(o.validate(), InputError);
  o.store = "file:";
  EXPECT_THROW(o.validate(), InputError);
  o.store = "file:/tmp/s";
  o.timeout_s = 0;
  EXPECT_THROW(o.validate(), InputError);
}

}  // namespace
}  // namespace cofs
