#include "runtime/device.h"

#include <torch/cuda.h>

#include "core/error.h"

namespace cofs {

c10::Device parse_device(const std::string& name) {
  c10::Device device(c10::kCPU);
  try {
    device = c10::Device(name);
  } catch (const std::exception&) {
    throw InputError("unknown device '" + name + "' (use cpu, cuda or cuda:N)");
  }
  if (device.is_cuda() && !torch::cuda::is_available()) {
    throw InputError("device '" + name + "' requested but this LibTorch build has no CUDA device");
  }
  return device;
}

}  // namespace cofs
