#pragma once
/// How musel's readers and writers treat files, process-wide: the input size limit, replacing
/// read-only files, and the temporaries of write_file_atomically on SIGINT and SIGTERM.
///
/// The largest input file every reader of musel reads (models, costs, traces, policies,
/// scenarios, arenas): `musel --max-input-size`. A regular file over it is refused before it is
/// read, a pipe when it passes it; devices and sockets are refused unread whatever the limit.
#include <cstdint>

namespace musel {

/// Process-wide; 1 GiB unless set.
void set_max_input_size(std::uint64_t bytes);
std::uint64_t max_input_size();

/// Whether write_file_atomically replaces a file without write permission (`musel ... --force`);
/// process-wide, false unless set. Either way a replaced file keeps its mode and a symbolic
/// link is written through to its target.
void set_replace_read_only(bool replace);

/// Installs SIGINT and SIGTERM handlers that remove the temporary files write_file_atomically
/// has open (a signal-safe registry: unlink only) and then end the process by the signal as
/// before. Temporaries a killed process (kill -9) left behind are removed by the next write
/// next to the same file: `.NAME.tmp.PID.N` of a PID that no longer runs.
void remove_temporaries_on_signals();

}  // namespace musel
