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
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <unordered_map>

#include "musel/dcm/protocol.hpp"
#include "musel/dcm/session.hpp"

namespace musel {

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
  /// Called on the server's thread for each session opened or closed, supervisor loaded and
  /// accept failure, with one line of text (no newline). The library itself never prints.
  std::function<void(std::string_view)> log;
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
  /// loopback or has `auth`, the supervisors folder exists. Throws std::runtime_error.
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
