#pragma once
/// Trace files (docs/identify.md): one mission per line, event names separated by blanks,
/// `#` to the end of a line is a comment.
#include <filesystem>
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

}  // namespace musel
