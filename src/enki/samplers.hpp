#pragma once
// Portable samplers for the arena's random streams, written out (as in src/sim/simulator.cpp)
// so that the same seed gives the same worlds with every standard library.
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>

namespace musel::detail {

inline double uniform01(std::mt19937_64& g) {
  return static_cast<double>(g() >> 11) * 0x1.0p-53;
}

/// Exponential by inversion; infinity for rate 0 (the clock never fires).
inline double exponential(std::mt19937_64& g, double rate) {
  const double u = uniform01(g);  // drawn whatever the rate, to keep the stream aligned
  if (rate <= 0.0) return std::numeric_limits<double>::infinity();
  return -std::log1p(-u) / rate;
}

/// Box–Muller, one value per call (the second is dropped to keep draws per call fixed).
inline double standard_normal(std::mt19937_64& g) {
  const double u1 = 1.0 - uniform01(g);
  const double u2 = uniform01(g);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace musel::detail
