// Where this process sits in a multi-process run: rank, world size, local rank and the
// rendezvous address, read from the environment that launchers set. Torch-free.
//
// Two conventions are understood, in this order:
//   torchrun / torch.distributed.launch / Kubernetes manifests:
//     RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR, MASTER_PORT
//   Slurm (srun):
//     SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID, and the master host from
//     SLURM_JOB_NODELIST (or SLURM_NODELIST): its first host; MASTER_ADDR / MASTER_PORT
//     override it when set.
// Neither set: a single process (rank 0 of 1). A variable that is set but malformed is an
// InputError naming it and its value.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace cofs {

struct LaunchEnv {
  int rank = 0;
  int world_size = 1;
  int local_rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  std::string source = "single";  // "single", "torchrun" or "slurm"
  bool distributed() const { return world_size > 1; }
  std::string describe() const;  // "rank 1 of 2 (torchrun, master 127.0.0.1:29500)"
};

// Reads the variables through `get` (returns nullptr for an unset variable).
LaunchEnv launch_env_from(const std::function<const char*(const char*)>& get);
// The same from this process's environment.
LaunchEnv launch_env();

// The first host of a Slurm node list: "node[03-05,9],gpu1" -> "node03",
// "a1,b2" -> "a1", "gpu-[12,14]" -> "gpu-12", "r[1-2]-n[3-4]" -> "r1-n3". InputError on an empty or
// malformed list.
std::string first_slurm_host(const std::string& nodelist);

}  // namespace cofs
