// Process set-up every cofs main calls first: thread counts for torch (intra- and
// inter-op) and OpenBLAS set together (their pools oversubscribe 2 cores otherwise),
// and one log line naming the BLAS library actually loaded and the malloc.
#pragma once

#include <string>

namespace cofs {

struct RuntimeConfig {
  int threads = 0;  // torch intra-op threads; 0 = all cores (std::thread::hardware_concurrency)
  int blas_threads = 1;  // OpenBLAS threads; torch already parallelises around its calls
  bool log = true;       // log the BLAS line at info level
  // The sampler's linear layers on 8-bit rows (model/packed_linear.h: set_packed_int8):
  // faster decoding, not bit-identical. Off by default.
  bool int8 = false;
};

// Applies the config (idempotent enough to call from tests) and returns a description
// such as "threads 2, BLAS openblas-pthread (/usr/lib/.../libblas.so.3), 1 BLAS thread".
std::string runtime_init(const RuntimeConfig& cfg = {});

// "tcmalloc" when the process allocates with tcmalloc (the cofs executable links it when
// it is installed, CMakeLists.txt), else "glibc".
std::string malloc_name();

// Path of the shared library that provides sgemm_, and whether it is OpenBLAS.
std::string blas_library_path();
bool blas_is_openblas();

}  // namespace cofs
