#pragma once
// Independent stages of an experiment on the machine's cores.
#include <cstddef>
#include <exception>
#include <functional>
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

}  // namespace musel::detail
