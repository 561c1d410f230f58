// The terminal progress line (progress.hpp).
#include "progress.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace musel::cli {

terminal_progress::terminal_progress(std::string label, bool enabled)
    : label_(std::move(label)), start_(std::chrono::steady_clock::now()) {
  const char* force = std::getenv("MUSEL_PROGRESS");
  const bool always = force && std::strcmp(force, "always") == 0;
  const bool never = force && std::strcmp(force, "never") == 0;
  on_ = enabled && !never && (always || ::isatty(STDERR_FILENO) != 0);
  last_ = start_ - std::chrono::seconds(1);
}

terminal_progress::~terminal_progress() {
  clear();
}

bool terminal_progress::due() {
  if (!on_) return false;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_ < std::chrono::milliseconds(100)) return false;
  last_ = now;
  return true;
}

void terminal_progress::line(std::string_view text) {
  if (!due()) return;
  // \r and "erase to the end of the line": the shorter line leaves nothing of the longer.
  std::fputs(fmt::format("\rmusel: {}: {}\x1b[K", label_, text).c_str(), stderr);
  std::fflush(stderr);
  drawn_ = true;
}

void terminal_progress::count(std::size_t done, std::size_t total, std::string_view unit,
                              std::string_view extra) {
  if (!on_) return;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double rate = seconds > 0 ? static_cast<double>(done) / seconds : 0.0;
  std::string text = total ? fmt::format("{} {}/{}", unit, short_count(static_cast<double>(done)),
                                         short_count(static_cast<double>(total)))
                           : fmt::format("{} {}", unit, short_count(static_cast<double>(done)));
  if (rate > 0) text += fmt::format(", {}/s", short_count(rate));
  if (total && rate > 0 && done < total)
    text += fmt::format(", ETA {:.0f} s", static_cast<double>(total - done) / rate);
  if (!extra.empty()) text += fmt::format(", {}", extra);
  line(text);
}

void terminal_progress::clear() {
  if (!drawn_) return;
  std::fputs("\r\x1b[K", stderr);
  std::fflush(stderr);
  drawn_ = false;
}

std::string short_count(double n) {
  if (n < 10000) return fmt::format("{:.0f}", n);
  if (n < 1e6) return fmt::format("{:.1f}k", n / 1e3);
  if (n < 1e9) return fmt::format("{:.2f}M", n / 1e6);
  return fmt::format("{:.2f}G", n / 1e9);
}

}  // namespace musel::cli
