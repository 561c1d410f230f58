#pragma once
// Wall-clock durations for reports ("seconds" in JSON, timings in Table IV).
#include <chrono>

namespace musel::detail {

using clock_type = std::chrono::steady_clock;

/// Seconds from t0 to now.
inline double seconds_since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}

}  // namespace musel::detail
