#include "dist/launch_env.h"

#include <cstdlib>

#include "core/error.h"
#include "core/parse.h"

namespace cofs {

namespace {

int parse_int(const char* name, const char* value, int lo, int hi) {
  const auto v = parse_integer_in(value, lo, hi);
  if (!v) {
    throw InputError(std::string("environment variable ") + name + "='" + value +
                     "' is not an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "]");
  }
  return static_cast<int>(*v);
}

}  // namespace

std::string LaunchEnv::describe() const {
  if (!distributed()) return "a single process";
  return "rank " + std::to_string(rank) + " of " + std::to_string(world_size) + " (" + source +
         ", master " + master_addr + ":" + std::to_string(master_port) + ")";
}

std::string first_slurm_host(const std::string& nodelist) {
  // The first entry ends at the first comma outside brackets.
  size_t end = 0;
  int depth = 0;
  for (; end < nodelist.size(); ++end) {
    const char c = nodelist[end];
    if (c == '[') ++depth;
    if (c == ']') --depth;
    if (depth < 0) break;
    if (c == ',' && depth == 0) break;
  }
  const std::string first = nodelist.substr(0, end);
  auto bad = [&]() { return InputError("Slurm node list '" + nodelist + "' is malformed"); };
  if (first.empty() || depth < 0) throw bad();
  // Every bracket group "[03-05,9]" becomes its first number "03".
  std::string host;
  for (size_t i = 0; i < first.size();) {
    if (first[i] == ']') throw bad();
    if (first[i] != '[') {
      host += first[i++];
      continue;
    }
    const size_t close = first.find(']', i);
    if (i == 0 || close == std::string::npos) throw bad();
    const std::string range = first.substr(i + 1, close - i - 1);
    const std::string start = range.substr(0, range.find_first_of("-,"));
    if (start.empty() || start.find_first_not_of("0123456789") != std::string::npos) throw bad();
    host += start;
    i = close + 1;
  }
  return host;
}

LaunchEnv launch_env_from(const std::function<const char*(const char*)>& get) {
  LaunchEnv e;
  const int kMaxWorld = 1 << 20;
  if (get("WORLD_SIZE") != nullptr) {
    e.source = "torchrun";
    e.world_size = parse_int("WORLD_SIZE", get("WORLD_SIZE"), 1, kMaxWorld);
    if (get("RANK") == nullptr && e.world_size > 1) {
      throw InputError("WORLD_SIZE=" + std::to_string(e.world_size) + " is set but RANK is not");
    }
    e.rank = get("RANK") ? parse_int("RANK", get("RANK"), 0, e.world_size - 1) : 0;
    e.local_rank =
        get("LOCAL_RANK") ? parse_int("LOCAL_RANK", get("LOCAL_RANK"), 0, kMaxWorld) : e.rank;
  } else if (get("SLURM_NTASKS") != nullptr && get("SLURM_PROCID") != nullptr) {
    e.source = "slurm";
    e.world_size = parse_int("SLURM_NTASKS", get("SLURM_NTASKS"), 1, kMaxWorld);
    e.rank = parse_int("SLURM_PROCID", get("SLURM_PROCID"), 0, e.world_size - 1);
    e.local_rank =
        get("SLURM_LOCALID") ? parse_int("SLURM_LOCALID", get("SLURM_LOCALID"), 0, kMaxWorld) : 0;
    const char* nodes =
        get("SLURM_JOB_NODELIST") ? get("SLURM_JOB_NODELIST") : get("SLURM_NODELIST");
    if (nodes != nullptr && get("MASTER_ADDR") == nullptr) e.master_addr = first_slurm_host(nodes);
  } else {
    return e;
  }
  if (get("MASTER_ADDR") != nullptr) {
    e.master_addr = get("MASTER_ADDR");
    if (e.master_addr.empty()) throw InputError("environment variable MASTER_ADDR is empty");
  }
  if (get("MASTER_PORT") != nullptr)
    e.master_port = parse_int("MASTER_PORT", get("MASTER_PORT"), 1, 65535);
  return e;
}

LaunchEnv launch_env() {
  return launch_env_from([](const char* name) { return std::getenv(name); });
}

}  // namespace cofs
