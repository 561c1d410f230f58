#pragma once
/// The DCM as a TCP server: JSON lines (docs/protocol.md), one session per connection, many
/// connections on one I/O thread (a request costs microseconds).
///
///     dcm_server srv(config, {.port = 0});
///     srv.start();                       // listening when it returns
///     tcp_link robot("127.0.0.1", srv.port());
///     ...
///     srv.stop();
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <variant>
#include <vector>

#include "musel/dcm/protocol.hpp"
#include "musel/dcm/session.hpp"

namespace musel {

/// TLS for the server (musel serve --tls-cert, --tls-key, --tls-client-ca; docs/deployment.md):
/// Asio's SSL over OpenSSL, TLS 1.2 or later. The JSON lines inside are the same.
struct dcm_tls_options {
  /// The server's certificate (PEM, the chain after it); empty: plain TCP.
  std::filesystem::path cert_file;
  /// Its private key (PEM, unencrypted).
  std::filesystem::path key_file;
  /// With it, every client must present a certificate signed by this CA (PEM), else the
  /// handshake fails; empty: clients are not asked for one.
  std::filesystem::path client_ca_file;
  bool enabled() const noexcept { return !cert_file.empty() || !key_file.empty(); }
};

/// One more field of a log record: a name and a string, integer, number or flag.
struct dcm_log_field {
  std::string name;
  std::variant<std::string, std::int64_t, double, bool> value;
};

/// What the server logs, as fields (musel serve --log-format json) and as one line of text.
struct dcm_log_record {
  std::string_view level;  ///< "info", "warning" or "error"
  /// What happened: accept, refuse, tls_failed, hello, unauthorized, load, load_failed,
  /// timeout, close, shutdown, accept_failed, error.
  std::string_view event;
  std::uint64_t session = 0;              ///< the session's number; 0 when there is none (yet)
  std::string_view peer;                  ///< the remote address and port; "" when there is none
  std::string_view message;               ///< the line `dcm_server_options::log` gets
  std::span<const dcm_log_field> fields;  ///< the event's own (counts, role, generation, ...)
};

struct dcm_server_options {
  /// The address to listen on. Loopback by default, deliberately: the protocol has no
  /// authentication, and "load" reads files on the server's machine.
  std::string host = "127.0.0.1";
  /// 0: an ephemeral port chosen by the system (see port()).
  std::uint16_t port = 0;
  /// Connections beyond this get a server_full error and are closed.
  std::size_t max_sessions = 256;
  /// Connections from one address beyond this are refused the same way (0: no limit), so
  /// that one host cannot take every session.
  std::size_t max_sessions_per_peer = 64;
  /// A session that sends nothing for this long gets a `timeout` error and is closed (0:
  /// never). The greeting announces it; tcp_link pings when it is idle for a third of it.
  std::chrono::milliseconds idle_timeout{60'000};
  /// The longest request line in bytes (before the newline); longer ones get line_too_long.
  std::size_t max_line = dcm_max_line;
  /// A connection whose unsent replies exceed this is not read until they drain, so a
  /// client that never reads cannot make the server buffer without bound.
  std::size_t max_pending_output = 1 << 20;
  /// Stop by itself once this many sessions have ended (0: never). For scripts and tests.
  std::size_t stop_after_sessions = 0;
  /// Whether "load" requests may replace the supervisor, and where from (--supervisors DIR,
  /// a size cap; inline always). A load runs on a worker thread: other sessions are answered
  /// meanwhile, the loading session's next requests wait for its reply.
  bool allow_load = true;
  dcm_load_options load;
  /// Tokens and roles (docs/deployment.md); none: every session may do everything, and the
  /// server listens on a loopback address only (start() refuses another).
  std::shared_ptr<const dcm_auth> auth;
  /// How long stop() waits for the sessions' last replies before it closes them anyway.
  std::chrono::milliseconds shutdown_grace{1000};
  /// How long a connection refused for its token waits before it is closed.
  std::chrono::milliseconds unauthorized_delay{1000};
  /// TLS (none by default). The handshake must end within the idle timeout (10 s when that
  /// is 0); a client whose first bytes are not a TLS handshake, or that sends nothing for
  /// `tls_plain_wait` (a plain robot waiting for its greeting), gets one plain `tls_required`
  /// error line instead of the greeting and is closed. Failures are logged as refusals.
  dcm_tls_options tls;
  std::chrono::milliseconds tls_plain_wait{1000};
  /// Called on the server's thread for each session opened or closed, supervisor loaded and
  /// accept failure, with one line of text (no newline). The library itself never prints.
  std::function<void(std::string_view)> log;
  /// The same events as records with their fields (both are called when both are set).
  std::function<void(const dcm_log_record&)> log_record;
};

/// A TCP server running a dcm on its own thread.
class dcm_server {
 public:
  /// Builds the dcm from `config` (throws model_error as dcm's constructor does).
  explicit dcm_server(dcm_server_config config, dcm_server_options options = {});
  /// Serves an existing dcm (shared with in-process sessions, say).
  explicit dcm_server(std::shared_ptr<dcm> d, dcm_server_options options = {});
  /// Stops the server if it runs.
  ~dcm_server();
  dcm_server(const dcm_server&) = delete;
  dcm_server& operator=(const dcm_server&) = delete;

  /// Binds, listens and starts the I/O thread; connections are accepted once it returns.
  /// Throws std::runtime_error naming the address ("cannot listen on 127.0.0.1:7000:
  /// Address already in use", or a non-loopback address without `auth`) and std::logic_error
  /// when called twice.
  void start();
  /// Checks `options` as start() would, without binding: the address resolves and is
  /// loopback or has `auth`, the supervisors folder exists, the TLS files can be read, the
  /// key is the certificate's and the client CA is a certificate. Throws std::runtime_error.
  static void check(const dcm_server_options& options);
  /// Stops accepting, tells every session `shutting_down` (after the replies already due,
  /// and a load in flight's if it ends within the grace), closes them within
  /// `shutdown_grace` and joins the thread. Safe from any thread but the server's own (its
  /// log callback), and more than once.
  void stop();
  /// Blocks until the server has stopped (by stop() or stop_after_sessions).
  void wait();
  /// As wait(), at most `timeout`; true when it has stopped.
  bool wait_for(std::chrono::milliseconds timeout);

  /// The bound port (after start()) and address.
  std::uint16_t port() const noexcept;
  const std::string& host() const noexcept;
  dcm& model() noexcept;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

}  // namespace musel
