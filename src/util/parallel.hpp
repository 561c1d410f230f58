#pragma once
// Independent stages of an experiment on the machine's cores.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <functional>
#include <span>
#include <thread>
#include <vector>

namespace musel::detail {

/// Runs the tasks, on up to `threads` threads (1: one after the other in the calling thread);
/// the first task's exception, by task order, is rethrown after all have ended.
inline void run_parallel(std::vector<std::function<void()>> tasks, std::size_t threads) {
  std::vector<std::exception_ptr> errors(tasks.size());
  auto guarded = [&](std::size_t i) {
    try {
      tasks[i]();
    } catch (...) {
      errors[i] = std::current_exception();
    }
  };
  if (threads <= 1 || tasks.size() <= 1) {
    for (std::size_t i = 0; i < tasks.size(); ++i) guarded(i);
  } else {
    std::vector<std::thread> pool;
    for (std::size_t i = 1; i < tasks.size(); ++i) pool.emplace_back(guarded, i);
    guarded(0);
    for (auto& t : pool) t.join();
  }
  for (auto& e : errors)
    if (e) std::rethrow_exception(e);
}

/// Row ranges [bounds[k], bounds[k + 1]) of a CSR's rows, `parts` of them, each with about the
/// same number of entries (offsets has rows + 1 entries).
inline std::vector<std::size_t> entry_balanced_ranges(std::span<const std::uint64_t> offsets,
                                                      std::size_t parts) {
  const std::size_t rows = offsets.size() - 1;
  std::vector<std::size_t> bounds(parts + 1, rows);
  bounds[0] = 0;
  for (std::size_t k = 1; k < parts; ++k) {
    const std::uint64_t want = offsets[rows] / parts * k;
    bounds[k] = static_cast<std::size_t>(
        std::lower_bound(offsets.begin(), offsets.end() - 1, want) - offsets.begin());
    bounds[k] = std::max(bounds[k], bounds[k - 1]);
  }
  return bounds;
}

}  // namespace musel::detail
