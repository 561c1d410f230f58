#pragma once
// The one set of portable samplers behind every seeded result in musel (the simulator, the
// arena, the generators, Q-learning, Monte Carlo, sampled walks, the DCM's decisions). The
// standard distributions differ between standard libraries; these are written out so that the
// same seed gives the same numbers everywhere, and "same seed, same result" rests on one copy.
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>

namespace musel::detail {

/// A double in [0, 1) from the top 53 bits of one draw.
inline double uniform01(std::mt19937_64& g) {
  return static_cast<double>(g() >> 11) * 0x1.0p-53;
}

/// Exponential by inversion; infinity, without a draw, for rate ≤ 0 (the clock never fires).
inline double exponential(std::mt19937_64& g, double rate) {
  if (rate <= 0.0) return std::numeric_limits<double>::infinity();
  return -std::log1p(-uniform01(g)) / rate;
}

/// The same, but drawing whatever the rate, so that a stream stays aligned when a rate is 0
/// (the arena's clocks).
inline double exponential_always_drawn(std::mt19937_64& g, double rate) {
  const double u = uniform01(g);
  if (rate <= 0.0) return std::numeric_limits<double>::infinity();
  return -std::log1p(-u) / rate;
}

/// Box–Muller, one value per call (the second is dropped to keep draws per call fixed).
inline double standard_normal(std::mt19937_64& g) {
  const double u1 = 1.0 - uniform01(g);
  const double u2 = uniform01(g);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

/// Gamma with the given mean and shape: Marsaglia–Tsang, shape < 1 by the boost U^(1/shape).
inline double gamma(std::mt19937_64& g, double mean, double shape) {
  const double k = shape;
  const double scale = mean / k;
  const double a = k < 1.0 ? k + 1.0 : k;
  const double d = a - 1.0 / 3.0;
  const double c = 1.0 / std::sqrt(9.0 * d);
  double x = 0.0;
  while (true) {
    const double z = standard_normal(g);
    const double v0 = 1.0 + c * z;
    if (v0 <= 0.0) continue;
    const double v = v0 * v0 * v0;
    const double u = uniform01(g);
    if (std::log(u) < 0.5 * z * z + d - d * v + d * std::log(v)) {
      x = d * v;
      break;
    }
  }
  if (k < 1.0) x *= std::pow(uniform01(g), 1.0 / k);
  return x * scale;
}

/// splitmix64's output function: seeds of independent streams from one seed.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

}  // namespace musel::detail
