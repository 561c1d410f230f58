#pragma once
/// The adaptive DCM's durable journal (`musel serve --adapt --state-dir DIR`): an append-only
/// log of typed records in DIR/journal, replayed in order when the server restarts. The
/// journal knows nothing of what the records mean; the caller defines the payloads. The file
/// format and its recovery rules are in docs/adaptation.md ("The journal").
///
///     musel::journal j(dir, identity, [&](std::uint8_t type, std::span<const std::byte> p) {
///       replay(type, p);                       // every record of the previous runs, in order
///     }, [&](std::string_view m) { log(m); });
///     j.append(1, bytes_of_mission);           // buffered
///     if (auto ec = j.sync()) log(ec.message());  // written and fdatasync'd, or cut back
///
/// One process at a time: the journal holds flock(2) on DIR/lock while it lives.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace musel {

class automaton;

/// The identity a DCM's journal is checked against: the model's name, its states, events
/// (uncontrollable ones marked) and transitions, by name, so that a journal of another model
/// is refused naming the first difference.
nlohmann::json model_identity(const automaton& plant, const std::string& model_name);

/// Called for each valid record on replay, in order: its type (1..255) and payload. The
/// payload's bytes are valid only during the call.
using journal_record_fn =
    std::function<void(std::uint8_t type, std::span<const std::byte> payload)>;
/// Receives one line of text (no newline) for each repair made while opening.
using journal_warn_fn = std::function<void(std::string_view message)>;

struct journal_options {
  /// fdatasync in sync(); false only for benchmarks and tests that say so (the records are
  /// then written but their durability is left to the kernel).
  bool sync = true;
};

/// The longest record (type byte and payload) the journal writes or accepts: 1 GiB. A
/// length field above it marks the record corrupt.
inline constexpr std::uint32_t journal_max_record = std::uint32_t{1} << 30;

class journal {
 public:
  /// Opens DIR/journal (creating DIR and the file when needed) and takes DIR/lock.
  /// - lock: flock(LOCK_EX|LOCK_NB) on DIR/lock, which holds the holder's pid as text. Held
  ///   by another process (or another journal object) it throws journal_error "DIR is in use
  ///   by another musel serve (pid N, DIR/lock); stop it or use another --state-dir".
  /// - a new or empty file: writes the magic and a header record holding `identity.dump()`
  ///   and syncs (the file and DIR).
  /// - an existing file: checks the magic (else journal_error "DIR/journal is not a musel
  ///   journal (bad magic at byte 0)"), reads the header record and compares its JSON with
  ///   `identity`; on a difference it throws journal_error naming the first mismatch by its
  ///   key path, e.g. "DIR/journal was written for another model: states: 43 in the
  ///   journal, 42 here" (an array's length), "...: states[7]: 'search' in the journal,
  ///   'searching' here" or "...: theta: 0.05 in the journal, 0.1 here". Then it replays
  ///   every record through on_record. The first record that is torn (it runs past the end
  ///   of the file) or corrupt (crc mismatch, length 0 or over journal_max_record, type 0)
  ///   ends the replay: the file is cut at that record's start (ftruncate + fsync) and `warn`
  ///   gets e.g. "DIR/journal: record 1234 at byte 56789 is torn (needs 40 bytes, 12 left):
  ///   cut the last 12 bytes; 1233 records kept". Records before it are all kept. A torn
  ///   header (a file shorter than the magic and its header record) starts a new journal,
  ///   with a warning; a corrupt header is refused (journal_error).
  /// If on_record throws, the exception propagates (the lock is released; the file has
  /// already been repaired).
  journal(const std::filesystem::path& dir, const nlohmann::json& identity,
          const journal_record_fn& on_record, const journal_warn_fn& warn = {},
          journal_options options = {});
  /// Syncs what was appended (errors swallowed) and releases the lock.
  ~journal();
  journal(const journal&) = delete;
  journal& operator=(const journal&) = delete;

  /// Buffers one record (type 1..255; throws std::invalid_argument for 0 or for a payload
  /// over journal_max_record - 1 bytes). Nothing reaches the disk before sync().
  void append(std::uint8_t type, std::span<const std::byte> payload);
  /// Writes the buffered records and fdatasyncs. On failure (ENOSPC, EFBIG, EIO, ...) the
  /// file is cut back to its size at the last successful sync (so it never holds a half
  /// record), the buffered records are dropped and the error is returned (not thrown); the
  /// journal stays usable and a later sync may succeed. Returns {} on success (also when
  /// nothing was buffered). A process that may hit RLIMIT_FSIZE must ignore SIGXFSZ to get
  /// EFBIG rather than be killed (musel serve does).
  std::error_code sync();
  /// Discards buffered, unsynced records.
  void discard();

  /// Valid records in the file (header excluded), after replay and syncs.
  std::uint64_t records() const { return records_; }
  /// The file's size after the last successful sync (or after opening).
  std::uint64_t bytes() const { return bytes_; }
  /// Records replayed when the journal was opened.
  std::uint64_t records_replayed() const { return replayed_; }
  /// Records appended and not yet synced.
  std::uint64_t records_pending() const { return pending_; }
  /// DIR/journal.
  const std::filesystem::path& file() const { return file_; }

 private:
  std::filesystem::path dir_;
  std::filesystem::path file_;
  journal_options options_;
  int lock_fd_ = -1;
  int fd_ = -1;  // DIR/journal, O_WRONLY | O_APPEND
  std::vector<std::byte> buffer_;
  std::uint64_t records_ = 0;
  std::uint64_t pending_ = 0;
  std::uint64_t bytes_ = 0;
  std::uint64_t replayed_ = 0;

  void close_fds() noexcept;
};

}  // namespace musel
