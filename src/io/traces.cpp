// Trace files (docs/identify.md): one mission per line, event names separated by blanks.
#include "musel/io/traces.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "util/files.hpp"

namespace musel {

std::vector<mission_trace> parse_traces(const std::string& text, const std::string& source) {
  std::vector<mission_trace> out;
  int line_no = 0;
  std::size_t pos = 0;
  while (pos <= text.size()) {
    if (pos == text.size()) break;
    ++line_no;
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    if (std::size_t nul = line.find('\0'); nul != std::string_view::npos) {
      throw parse_error(diagnostic{source, line_no, static_cast<int>(nul) + 1,
                                   "a NUL byte: this is not a trace file"});
    }
    if (std::size_t hash = line.find('#'); hash != std::string_view::npos)
      line = line.substr(0, hash);
    mission_trace m;
    m.line = line_no;
    std::size_t i = 0;
    auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
    while (i < line.size()) {
      while (i < line.size() && blank(line[i])) ++i;
      std::size_t j = i;
      while (j < line.size() && !blank(line[j])) ++j;
      if (j > i) m.events.emplace_back(line.substr(i, j - i));
      i = j;
    }
    if (!m.events.empty()) out.push_back(std::move(m));
  }
  return out;
}

std::vector<mission_trace> read_traces(const std::filesystem::path& file) {
  return parse_traces(detail::read_file(file, "the trace file"), file.string());
}

std::string to_trace_text(const std::vector<mission_trace>& traces) {
  std::string out;
  for (const auto& m : traces) {
    for (std::size_t i = 0; i < m.events.size(); ++i) {
      if (i) out += ' ';
      out += m.events[i];
    }
    out += '\n';
  }
  return out;
}

trace_file_writer::trace_file_writer(std::optional<std::filesystem::path> file, std::string header)
    : file_(std::move(file)), header_(std::move(header)) {
  if (!file_) return;
  const std::string partial = file_->string() + ".partial";
  fd_ = ::open(partial.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0)
    throw std::runtime_error(
        fmt::format("cannot write the trace file {}: {}", partial, std::strerror(errno)));
  syncer_ = std::thread([this] { sync_loop(); });
  append(header_);
}

trace_file_writer::~trace_file_writer() {
  if (fd_ < 0) return;
  try {
    if (!finished_)
      append(fmt::format("# interrupted: {} mission{} above; the run stopped before its end\n",
                         missions_, missions_ == 1 ? "" : "s"));
    flush();
  } catch (const std::exception&) {  // a destructor reports nothing more
  }
  {
    std::lock_guard lock(m_);
    stopping_ = true;
  }
  cv_.notify_all();
  syncer_.join();
  ::close(fd_);
}

void trace_file_writer::sync_loop() {
  std::unique_lock lock(m_);
  for (;;) {
    cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
    if (queue_.empty()) return;  // stopping, and everything is out
    std::string text;
    text.swap(queue_);
    busy_ = true;
    lock.unlock();
    std::string error;
    const char* p = text.data();
    std::size_t left = text.size();
    while (left > 0 && error.empty()) {
      const ssize_t n = ::write(fd_, p, left);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        error = std::strerror(errno);
        break;
      }
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    if (error.empty() && ::fdatasync(fd_) != 0) error = std::strerror(errno);
    lock.lock();
    busy_ = false;
    if (!error.empty() && error_.empty())
      error_ = fmt::format("cannot write the trace file {}.partial: {}", file_->string(), error);
    cv_.notify_all();
  }
}

void trace_file_writer::append(const std::string& text) {
  if (fd_ < 0) return;
  std::lock_guard lock(m_);
  if (!error_.empty()) throw std::runtime_error(error_);
  queue_ += text;
  cv_.notify_all();
}

void trace_file_writer::flush() {
  if (fd_ < 0) return;
  std::unique_lock lock(m_);
  cv_.wait(lock, [&] { return queue_.empty() && !busy_; });
  if (!error_.empty()) throw std::runtime_error(error_);
}

void trace_file_writer::add(const mission_trace& mission, const std::string& note) {
  std::string line = note.empty() ? std::string() : "# " + note + "\n";
  line += to_trace_text({mission});
  ++missions_;
  if (!file_) return;
  body_ += line;
  append(line);
}

void trace_file_writer::finish(std::optional<std::string> header) {
  finished_ = true;
  if (!file_) return;
  flush();  // an error of the partial file is the run's error too
  write_file_atomically(*file_, (header ? *header : header_) + body_);
  std::error_code ec;
  std::filesystem::remove(file_->string() + ".partial", ec);
}

}  // namespace musel
