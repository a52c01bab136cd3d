// Floating-point work done by the inference kernels, for `cofs bench`'s achieved GFLOP/s.
//
// The kernels that carry a sampler's arithmetic add what they compute: the packed linear
// layers and their BLAS fallback (2 m in out), attention (4 B H Tq Tk dh: scores and the
// weighted sum), and the boundary encoder's folded convolutions (2 per multiply-add).
// Element-wise work (softmax, layer norm, GELU, sampling) is not counted: the rate is
// the one a GEMM rate is compared with. One process-wide relaxed atomic; reading it
// around a call gives the work of that call when nothing else runs beside it.
#pragma once

#include <cstdint>

namespace cofs {

// Adds `flops` to the process-wide count.
void count_flops(double flops);

// FLOPs counted since the process started.
double flops_counted();

}  // namespace cofs
