#pragma once
// Whole-file reading for every reader of musel (models, costs, traces, policies, scenarios,
// arenas, .gen files): one place for the errors a missing, unreadable or wrong file gives.
#include <filesystem>
#include <string>

namespace musel::detail {

/// The bytes of `file`. Throws parse_error located at the file, naming `what` ("the file",
/// "the trace file"): "cannot open WHAT: REASON", "is a folder, not WHAT", "cannot read WHAT".
std::string read_file(const std::filesystem::path& file, const std::string& what);

}  // namespace musel::detail
