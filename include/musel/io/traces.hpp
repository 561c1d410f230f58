#pragma once
/// Trace files (docs/identify.md): one mission per line, event names separated by blanks,
/// `#` to the end of a line is a comment.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "musel/identify/traces.hpp"

namespace musel {

/// The traces of a file, blank and comment-only lines left out. Never fails on event names
/// (names the model does not know are unmodelled events, judged by identify()); throws
/// parse_error only for text that is not a trace (a NUL byte, invalid UTF-8 is accepted).
///
///     auto t = parse_traces("start_mission search\n# comment\n", "t.txt");  // one mission
std::vector<mission_trace> parse_traces(const std::string& text, const std::string& source);
/// Reads a trace file; throws parse_error when it cannot be read.
std::vector<mission_trace> read_traces(const std::filesystem::path& file);

/// Trace text of the given missions (the inverse of parse_traces, without comments).
std::string to_trace_text(const std::vector<mission_trace>& traces);

/// A trace file written as missions finish: the text so far goes to FILE.partial after every
/// mission and FILE is written (atomically) by finish(), so a run that dies leaves its
/// finished missions and never a half-written FILE. Without a file it writes nothing.
///
///     trace_file_writer w("run.txt", "# my robot, seed 7\n");
///     w.add(mission_trace{{"start_mission", "search"}});
///     w.finish();
class trace_file_writer {
 public:
  /// `header` (comment lines, each ending in a newline) starts the file.
  trace_file_writer(std::optional<std::filesystem::path> file, std::string header);
  /// Appends one mission's line and rewrites FILE.partial. Throws std::runtime_error on I/O
  /// failure.
  void add(const mission_trace& mission);
  /// Writes FILE and removes FILE.partial.
  void finish();

 private:
  void flush() const;
  std::optional<std::filesystem::path> file_;
  std::string text_;
};

}  // namespace musel
