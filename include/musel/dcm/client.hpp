#pragma once
/// The robot's end of the DCM over TCP: a dcm_link speaking the JSON lines of
/// docs/protocol.md, with timeouts, and a raw-line interface for tests and tools.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include <nlohmann/json_fwd.hpp>

#include "musel/dcm/link.hpp"

namespace musel {

/// TLS for the link (musel robot --tls-ca; a server started with --tls-cert). The server's
/// certificate must be signed by `ca_file` and name the host (or `server_name`).
struct tcp_link_tls {
  /// The CA (PEM) the server's certificate must be signed by; required.
  std::filesystem::path ca_file;
  /// The client's own certificate and key (PEM), for a server with --tls-client-ca.
  std::filesystem::path cert_file;
  std::filesystem::path key_file;
  /// The name the certificate must carry (a DNS name or an IP address); empty: the host
  /// connected to. Also sent as SNI when it is a name.
  std::string server_name;
};

struct tcp_link_options {
  /// How long connecting and reading the greeting may take.
  std::chrono::milliseconds connect_timeout{5000};
  /// How long a request may wait for its reply.
  std::chrono::milliseconds timeout{10000};
  /// The longest line accepted from the server (the greeting lists every event).
  std::size_t max_line = 16u << 20;
  /// The token to send when the server asks for one (musel serve --auth); never logged.
  std::string token;
  /// TLS (none: plain TCP).
  std::optional<tcp_link_tls> tls;
};

/// What the DCM answered to a load.
struct dcm_load_reply {
  std::string supervisor;  ///< its name, as the DCM's stats report it
  std::uint64_t generation = 0;
};

/// A session with a DCM server over TCP (TCP_NODELAY, blocking requests with timeouts). Every
/// failure to reach the server (refused, closed, timed out, or a reply that is not one)
/// throws dcm_unavailable, after which the link stays closed until reconnect().
///
///     tcp_link robot("127.0.0.1", port);
///     robot.reset(1);
///     dcm_reply r = robot.report("find_enemy", offered);
class tcp_link final : public dcm_link {
 public:
  /// Connects (with TLS: the handshake, the server's certificate verified) and reads the
  /// greeting. Throws dcm_unavailable, and std::runtime_error for TLS files that cannot be
  /// read (before connecting).
  tcp_link(std::string host, std::uint16_t port, tcp_link_options options = {});
  ~tcp_link() override;
  tcp_link(const tcp_link&) = delete;
  tcp_link& operator=(const tcp_link&) = delete;

  dcm_reply reset(std::uint64_t seed) override;
  dcm_reply report(std::string_view event, std::span<const std::string> offered = {}) override;
  dcm_reply decide(std::span<const std::string> offered = {}) override;
  /// Asks the DCM to load the supervisor `name` of its supervisors folder (musel serve
  /// --supervisors DIR; docs/protocol.md "Load"), taken at each session's next reset. Needs
  /// an operator session. Throws dcm_unavailable as every request, and model_error with the
  /// DCM's message when it refuses.
  dcm_load_reply load(const std::string& name);
  /// The same with the supervisor's text in the request (a policy JSON or a model), named
  /// `name` in the DCM's greetings and stats ("": its automaton's name, else "inline").
  dcm_load_reply load_inline(const std::string& text, const std::string& name = {});
  /// The DCM's adaptation state (the `adaptation` reply, docs/protocol.md); `per_state` false
  /// asks for the summary only. Throws model_error with the DCM's message when it refuses
  /// (a server without --adapt).
  nlohmann::json adaptation(bool per_state = true);
  /// Polls the socket without blocking: false (and the link closed) when the server has
  /// closed the connection or it failed.
  bool probe() override;
  /// Sends `where` as the `pose` field of the next event or decide request.
  void pose(const dcm_pose& where) override;

  /// The server's hello line of this connection, and the session number in it.
  const std::string& greeting() const noexcept;
  std::uint64_t session() const noexcept;

  /// Sends one line (a newline is appended; `line` must not contain one).
  void send_line(std::string_view line);
  /// The next line from the server (without its newline), waiting at most the timeout.
  std::string read_line();
  /// send_line, then read_line.
  std::string request(std::string_view line);

  /// Says "bye" (waiting briefly for the answer) and closes; the link is then closed.
  void close();
  /// A new connection to the same server: a new session, at the initial state.
  void reconnect();
  bool connected() const noexcept;

 private:
  dcm_reply call(std::string line);
  std::optional<dcm_pose> pose_;  // for the next event or decide
  struct impl;
  std::unique_ptr<impl> impl_;
};

}  // namespace musel
