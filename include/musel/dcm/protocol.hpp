#pragma once
/// The DCM's wire protocol without the wire: one connection's JSON lines in, JSON lines out
/// (docs/protocol.md). The TCP server frames lines and hands them here; tests can drive a
/// connection directly.
#include <chrono>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include "musel/dcm/auth.hpp"
#include "musel/dcm/session.hpp"

namespace musel {

/// The protocol version in every greeting.
inline constexpr int dcm_protocol_version = 1;
/// The default longest line (bytes before the newline) a server accepts.
inline constexpr std::size_t dcm_max_line = 64 * 1024;

/// The adaptation state as the `adaptation` reply carries it (docs/protocol.md), without
/// "type" and "ok"; `per_state` false leaves out the per-state and per-event detail.
nlohmann::ordered_json adaptation_to_json(const adaptation_status& s, const dcm& d,
                                          bool per_state = true);

/// An `adaptation` reply (as adaptation_to_json makes it, or as a client received it) for a
/// person: the summary, the redesigns as a table and, with `states`, a row per visited state.
std::string adaptation_text(const nlohmann::json& reply, bool states);

/// Where `load` may take supervisors from (docs/protocol.md, "Load"): files in `folder`, by
/// plain name (empty: no file loads), or inline in the request.
struct dcm_load_options {
  std::filesystem::path folder;
  /// The largest supervisor file (64 MiB): a larger one, or a device, is refused unread.
  std::size_t max_bytes = std::size_t{64} << 20;
};

/// What a load did, computed off the I/O thread (dcm_connection::handle_or_defer) and turned
/// into the reply on it (dcm_connection::finish).
struct dcm_load_result {
  bool ok = false;
  std::uint64_t generation = 0;
  dcm_error code = dcm_error::none;
  std::string message;  ///< for the client: says what kind of problem, quotes no file content
  std::string log;      ///< for the server's log: what was loaded, or the full located error
  nlohmann::ordered_json id;
  bool has_id = false;
  bool missing = false;  ///< the named file is not in the supervisors folder
};

/// Loads the supervisor file `name` of `o.folder` into `d` as a `load` request by name does
/// (the same checks: plain name, inside the folder, a regular file within the size cap; the
/// same messages). Never throws for a bad file: the result says what went wrong.
dcm_load_result load_named_supervisor(dcm& d, const dcm_load_options& o, const std::string& name);

/// One connection: its session and the translation of requests and replies. A malformed or
/// refused request gets an error reply and changes nothing; the connection stays usable.
///
///     dcm_connection c(d);
///     send(c.greeting());
///     send(c.handle(R"({"type":"reset","seed":1})"));
class dcm_connection {
 public:
  /// Opens a session on `d` (which must outlive the connection). `allow_load`: whether
  /// "load" requests may replace the DCM's supervisor; `max_line` is announced in the greeting.
  /// With `auth` (which must outlive the connection) the first request must be a hello with a
  /// valid token; the token's role then limits the requests (docs/protocol.md).
  explicit dcm_connection(dcm& d, bool allow_load = true, std::size_t max_line = dcm_max_line,
                          const dcm_auth* auth = nullptr);

  /// The hello line (without the newline).
  std::string greeting() const;
  /// The reply to one request line (without its newline; a final '\r' is ignored). Never
  /// throws for bad input. A load runs here too (see handle_or_defer for a server).
  std::string handle(std::string_view line);
  /// As handle, except that a load is returned as a job: run it on another thread, then give
  /// its result to finish() on this connection's thread for the reply. Other sessions are
  /// answered meanwhile; this one's later requests should wait (replies stay in order).
  struct deferred {
    std::function<dcm_load_result()> run;
  };
  std::variant<std::string, deferred> handle_or_defer(std::string_view line);
  std::string finish(const dcm_load_result& result);
  /// Where loads come from (default: inline only).
  void set_load_options(dcm_load_options o) { load_ = std::move(o); }
  /// The server's idle timeout, announced in the greeting (0: none).
  void set_idle_timeout(std::chrono::milliseconds t) { idle_timeout_ = t; }
  /// The error a session gets before the server closes it for its silence.
  std::string timed_out(std::chrono::milliseconds after);
  /// The error every session gets when the server stops.
  std::string shutting_down();
  /// The error reply for a line longer than the limit (counted as an error).
  std::string line_too_long(std::size_t limit);
  /// True once a "bye" has been answered: the server closes after sending the reply.
  bool closing() const noexcept { return closing_; }
  /// True after a request without a valid token: closing() too, and the server waits a
  /// little before it closes, to slow down guessing.
  bool refused() const noexcept { return refused_; }
  /// Who the session is (after its hello; without auth, an unnamed operator).
  const std::optional<dcm_principal>& principal() const noexcept { return principal_; }

  dcm_session& session() noexcept { return session_; }
  const dcm_session& session() const noexcept { return session_; }

 private:
  dcm& dcm_;
  dcm_session session_;
  bool allow_load_;
  std::size_t max_line_;
  bool closing_ = false;
  bool refused_ = false;
  const dcm_auth* auth_;
  std::optional<dcm_principal> principal_;
  dcm_load_options load_;
  std::chrono::milliseconds idle_timeout_{0};
  std::string full_greeting() const;
  nlohmann::ordered_json refusal(const std::string& message);
};

}  // namespace musel
