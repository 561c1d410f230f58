// Trace files (docs/identify.md): one mission per line, event names separated by blanks.
#include "musel/io/traces.hpp"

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
    : file_(std::move(file)), text_(std::move(header)) {
  flush();
}

void trace_file_writer::add(const mission_trace& mission) {
  text_ += to_trace_text({mission});
  flush();
}

void trace_file_writer::finish() {
  if (!file_) return;
  write_file_atomically(*file_, text_);
  std::error_code ec;
  std::filesystem::remove(file_->string() + ".partial", ec);
}

void trace_file_writer::flush() const {
  if (file_) write_file_atomically(file_->string() + ".partial", text_);
}

}  // namespace musel
