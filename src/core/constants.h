// Numeric constants shared by every area of cofs: one pi, and the degree conversions that
// the CLI, the sampler's yaw snap, the metrics and the synthetic generator use. Torch-free,
// header-only.
#pragma once

namespace cofs {

inline constexpr double kPi = 3.14159265358979323846;

constexpr double deg_to_rad(double deg) {
  return deg * kPi / 180.0;
}
constexpr double rad_to_deg(double rad) {
  return rad * 180.0 / kPi;
}

}  // namespace cofs
