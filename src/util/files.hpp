#pragma once
// Whole-file reading for every reader of musel (models, costs, traces, policies, scenarios,
// arenas, .gen files): one place for the errors a missing, unreadable or wrong file gives.
#include <cstdint>
#include <filesystem>
#include <string>

namespace musel::detail {

/// The bytes of `file`. Throws parse_error located at the file, naming `what` ("the file",
/// "the trace file"): "cannot open WHAT: REASON", "is a folder, not WHAT", "is a character
/// device, not WHAT" (devices and sockets are refused unread, links followed; pipes are read),
/// "WHAT is larger than the input limit of 1 GiB (--max-input-size)", "cannot read WHAT".
std::string read_file(const std::filesystem::path& file, const std::string& what);

/// `file` opened for reading after read_file's checks (the same errors, before any byte is
/// read); the caller closes the descriptor and enforces the limit on what it reads (pipes).
int open_input(const std::filesystem::path& file, const std::string& what);
/// Throws read_file's "larger than the input limit" parse_error.
[[noreturn]] void throw_too_big(const std::filesystem::path& file, const std::string& what,
                                std::uint64_t limit);

/// The input limit of read_file (default 1 GiB), process-wide; musel::set_max_input_size
/// (musel/io/file_policy.hpp) is its public face.
void set_max_input_size(std::uint64_t bytes);
std::uint64_t max_input_size();

}  // namespace musel::detail
