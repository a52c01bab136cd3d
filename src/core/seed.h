// The one seed mixer of cofs: SplitMix64 (Steele, Lea, Flood 2014; the generator Java's
// SplittableRandom and most shuffles-by-counter use). Every derived seed (per step, per
// sample, per chunk, per room, per split) goes through these functions, so that a result
// depends on the integers that name it and never on the standard library's
// distributions, which differ between platforms. Torch-free, header-only.
#pragma once

#include <cstdint>

namespace cofs {

inline constexpr uint64_t kSplitMixGamma = 0x9e3779b97f4a7c15ULL;  // 2^64 / golden ratio

// SplitMix64's output function: a bijection that spreads nearby inputs over all 64 bits.
constexpr uint64_t splitmix64_finalise(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// The SplitMix64 value of state x: splitmix64_finalise(x + gamma).
constexpr uint64_t splitmix64(uint64_t x) {
  return splitmix64_finalise(x + kSplitMixGamma);
}

// The counter-based generator: the value of `state`, then advances it by gamma.
inline uint64_t splitmix64_next(uint64_t& state) {
  const uint64_t r = splitmix64(state);
  state += kSplitMixGamma;
  return r;
}

// A 64-bit mix of several integers, for per-step / per-sample seeds:
// splitmix64(splitmix64(splitmix64(a) ^ b) ^ c).
constexpr uint64_t seed_mix(uint64_t a, uint64_t b, uint64_t c = 0) {
  return splitmix64(splitmix64(splitmix64(a) ^ b) ^ c);
}

}  // namespace cofs
