#pragma once
/// The DCM's wire protocol without the wire: one connection's JSON lines in, JSON lines out
/// (docs/protocol.md). The TCP server frames lines and hands them here; tests can drive a
/// connection directly.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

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
  /// throws for bad input.
  std::string handle(std::string_view line);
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
  std::string full_greeting() const;
};

}  // namespace musel
