#include "runtime/runtime.h"

#include <dlfcn.h>

#include <ATen/Parallel.h>
#include <spdlog/spdlog.h>

#include <thread>

#include "model/packed_linear.h"

namespace cofs {

std::string blas_library_path() {
  void* sym = ::dlsym(RTLD_DEFAULT, "sgemm_");
  if (sym == nullptr) return "";
  Dl_info info{};
  if (::dladdr(sym, &info) == 0 || info.dli_fname == nullptr) return "";
  return info.dli_fname;
}

bool blas_is_openblas() {
  return ::dlsym(RTLD_DEFAULT, "openblas_get_config") != nullptr;
}

std::string malloc_name() {
  return ::dlsym(RTLD_DEFAULT, "tc_malloc") != nullptr ? "tcmalloc" : "glibc";
}

std::string runtime_init(const RuntimeConfig& cfg) {
  int threads = cfg.threads;
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  at::set_num_threads(threads);
  static bool interop_set = false;  // may be set only once per process
  if (!interop_set) {
    try {
      at::set_num_interop_threads(1);
    } catch (const std::exception&) {
    }
    interop_set = true;
  }
  std::string blas = "reference/unknown BLAS";
  if (blas_is_openblas()) {
    using SetThreads = void (*)(int);
    using GetConfig = char* (*)();
    if (auto set =
            reinterpret_cast<SetThreads>(::dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) {
      set(std::max(1, cfg.blas_threads));
    }
    blas = "OpenBLAS";
    if (auto get = reinterpret_cast<GetConfig>(::dlsym(RTLD_DEFAULT, "openblas_get_config"))) {
      blas += std::string(" [") + get() + "]";
    }
  }
  set_packed_int8(cfg.int8);
  if (cfg.int8 && !packed_int8_enabled())
    spdlog::warn("runtime: --int8 needs a CPU with AVX2 and FMA; the layers stay in float");
  const std::string path = blas_library_path();
  std::string desc = "torch threads " + std::to_string(threads) + ", BLAS " + blas + " (" +
                     (path.empty() ? "sgemm_ not found" : path) + "), " +
                     std::to_string(std::max(1, cfg.blas_threads)) + " BLAS thread(s), malloc " +
                     malloc_name() + (packed_int8_enabled() ? ", 8-bit linear layers" : "");
  if (cfg.log) {
    if (blas_is_openblas()) {
      spdlog::info("runtime: {}", desc);
    } else {
      spdlog::warn("runtime: {} -- not OpenBLAS: install libopenblas0-pthread (about 20x faster)",
                   desc);
    }
  }
  return desc;
}

}  // namespace cofs
