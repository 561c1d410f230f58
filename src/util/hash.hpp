#pragma once
// Hashing for the state tables of composition and supcon.
#include <cstdint>

namespace musel::detail {

/// murmur3's 64-bit finaliser: a bijection with full avalanche.
inline std::uint64_t fmix64(std::uint64_t x) {
  x ^= x >> 33;
  x *= 0xff51afd7ed558ccdULL;
  x ^= x >> 33;
  x *= 0xc4ceb9fe1a85ec53ULL;
  x ^= x >> 33;
  return x;
}

}  // namespace musel::detail
