#pragma once
/// Trace files (docs/identify.md): one mission per line, event names separated by blanks,
/// `#` to the end of a line is a comment.
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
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

/// A trace file written as missions finish: each mission's line is appended to FILE.partial
/// and fdatasync'ed by a thread of the writer's (constant work per mission, whatever ran
/// before, and the run does not wait for the disk: lines that arrive during a sync go out
/// together with the next one), and FILE is written
/// (atomically) by finish(), so a run that dies leaves its finished missions and never a
/// half-written FILE. A writer destroyed before finish() (the run threw) ends FILE.partial
/// with a comment saying so. Without a file it writes nothing.
///
///     trace_file_writer w("run.txt", "# my robot, seed 7\n");
///     w.add(mission_trace{{"start_mission", "search"}});
///     w.finish("# my robot, seed 7, 1 mission\n");
class trace_file_writer {
 public:
  /// `header` (comment lines, each ending in a newline) starts FILE.partial. Throws
  /// std::runtime_error when FILE.partial cannot be created.
  trace_file_writer(std::optional<std::filesystem::path> file, std::string header);
  ~trace_file_writer();
  trace_file_writer(const trace_file_writer&) = delete;
  trace_file_writer& operator=(const trace_file_writer&) = delete;
  /// Appends one mission's line, after `note` as a comment line when not empty (a mission cut
  /// short, say). Throws std::runtime_error on I/O failure.
  void add(const mission_trace& mission, const std::string& note = "");
  /// Writes FILE, with `header` in place of the first one when given (the real range of
  /// missions, known only now), and removes FILE.partial.
  void finish(std::optional<std::string> header = std::nullopt);
  /// Waits until every line added so far is on disk. Throws std::runtime_error when it
  /// could not be written.
  void flush();
  std::size_t missions() const noexcept { return missions_; }

 private:
  void append(const std::string& text);  // queued for the syncer; rethrows its error
  void sync_loop();
  std::optional<std::filesystem::path> file_;
  std::string header_;
  std::string body_;
  std::size_t missions_ = 0;
  int fd_ = -1;
  bool finished_ = false;
  std::mutex m_;
  std::condition_variable cv_;
  std::string queue_;
  bool busy_ = false, stopping_ = false;
  std::string error_;
  std::thread syncer_;
};

}  // namespace musel
