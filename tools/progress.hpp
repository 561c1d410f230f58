#pragma once
// Signs of life for long work (docs/cli.md, "Progress"): one line on stderr, redrawn in
// place at most ten times a second, only when stderr is a terminal and --quiet is off, and
// erased when the work ends, so that logs and pipes never see it.
#include <chrono>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace musel::cli {

class terminal_progress {
 public:
  /// `label`: what the line is about ("compose", "measure"). Shown only when `enabled` and
  /// stderr is a terminal (MUSEL_PROGRESS=always forces it, for the tests; =never hides it).
  terminal_progress(std::string label, bool enabled);
  ~terminal_progress();
  terminal_progress(const terminal_progress&) = delete;
  terminal_progress& operator=(const terminal_progress&) = delete;

  bool shown() const noexcept { return on_; }
  /// "musel: LABEL: text", at most every 100 ms (the last call wins at the end).
  void line(std::string_view text);
  /// "WHAT done/total, R/s, ETA T" (total 0: unknown, "WHAT done, R/s"), then `extra`.
  void count(std::size_t done, std::size_t total, std::string_view what,
             std::string_view extra = {});
  /// Erases the line (also done by the destructor).
  void clear();

 private:
  bool due();
  std::string label_;
  bool on_ = false;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_, last_;
};

/// "1234", "12.3k", "4.56M": a count for a person.
std::string short_count(double n);

}  // namespace musel::cli
