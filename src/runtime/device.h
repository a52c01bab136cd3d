// The --device option: "cpu", "cuda" or "cuda:N", checked against this LibTorch build.
#pragma once

#include <c10/core/Device.h>

#include <string>

namespace cofs {

// Throws InputError for an unknown device string or a CUDA device this build lacks.
c10::Device parse_device(const std::string& name);

}  // namespace cofs
