#pragma once
/// The live view of a DCM over HTTP (musel serve --http; docs/protocol.md, "HTTP API"): the
/// page's files, a JSON API under /api/ read from the DCM's own state (dcm::live(), which the
/// dcm must be built with), a Server-Sent Events stream, and the operator's actions. Served
/// by cpp-httplib (Debian's libcpp-httplib-dev) on threads of its own, so the robots' I/O
/// thread never waits for a page.
///
///     http_view view(server.model(), {.port = 8080, .auth = auth});
///     view.start();
///     ...
///     view.stop();
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "musel/dcm/auth.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"

namespace musel {

/// A file of the page, served as is without a token.
struct http_asset {
  std::string_view path;  ///< "/", "/app.js", ...
  std::string_view content_type;
  std::string_view bytes;
};

/// How the view's threads share the CPU with the robots (http_view_options::scheduling).
enum class view_scheduling {
  /// SCHED_OTHER: the robots' own class; the view's weight is its nice's.
  normal,
  /// SCHED_BATCH: a fair share, but its wake-ups do not preempt a running thread. Did not keep
  /// the robots' p99 within 10 % in bench_http_view (bench/README.md, "live view").
  batch,
  /// SCHED_IDLE: the lowest weight there is, and any robot thread that wakes preempts the
  /// view at once. The view runs on what the robots leave: the robots' p99 within 10 % of no
  /// view. On a machine whose cores are all busy with other work it gets almost nothing (the
  /// page did not load in 30 s beside two busy loops), and it cannot leave the class again.
  idle,
};

struct http_view_options {
  /// Loopback by default; any other address needs `auth`, as the robot port does.
  std::string host = "127.0.0.1";
  std::uint16_t port = 0;  ///< 0: a free port (see port())
  /// With tokens, every /api/ request needs `Authorization: Bearer <token>`; any valid token
  /// views, the operator endpoints need an operator's.
  std::shared_ptr<const dcm_auth> auth;
  /// Without `auth`, the operator endpoints are refused (403) unless this is set (musel serve
  /// --http-operator; the address is then loopback, so only this machine's users reach them).
  bool open_operator = false;
  /// Where POST /api/operator/load takes supervisors from (musel serve --supervisors).
  dcm_load_options load;
  /// The page's files (the embedded bundle); none: / answers 404.
  std::span<const http_asset> assets;
  /// HTTPS with the robot port's certificate and key (--tls-cert, --tls-key).
  dcm_tls_options tls;
  /// Open streams at most; one more gets 503. Each holds one of the server's threads.
  std::size_t max_streams = 128;
  /// The largest request body; larger ones get 413.
  std::size_t max_body = 64 * 1024;
  /// Stream updates at most this often (coalesced), and a comment this often when idle.
  std::chrono::milliseconds stream_period{100};
  std::chrono::milliseconds heartbeat{15'000};
  /// The arena's static geometry for GET /api/arena (musel paper --live), a JSON object's
  /// text: the answer is it with `time` and `robots` (the open sessions' latest poses)
  /// added. None: /api/arena answers 404. Not an object: the constructor throws
  /// std::invalid_argument.
  std::optional<std::string> arena;
  /// Added to the nice value of the thread that calls start() to give the view's threads
  /// theirs (its listener, request and stream threads and the broadcaster; Linux, at most 19),
  /// so that on a busy machine the DCM's robot I/O thread goes first and a burst of page work
  /// does not delay a robot's reply. 0 (the default): the robots' priority. +10 took the
  /// robots' p99 from +15 % to +8.9 % (its 95 % interval up to +11 %) in bench_http_view and
  /// slows the page on a machine with no core to spare; +19 starves it (bench/README.md,
  /// "live view").
  int nice = 0;
  /// The view's threads' Linux scheduling class (at `nice`); see view_scheduling.
  view_scheduling scheduling = view_scheduling::normal;
  /// One line per start, operator action and refusal (no newline); any thread.
  std::function<void(std::string_view)> log;
};

class http_view {
 public:
  /// `d` must outlive the view and be built with dcm_server_config::live (else
  /// std::invalid_argument).
  http_view(dcm& d, http_view_options options);
  ~http_view();
  http_view(const http_view&) = delete;
  http_view& operator=(const http_view&) = delete;

  /// Binds and starts serving; throws std::runtime_error naming the address (in use, cannot
  /// resolve, not loopback without auth, TLS files unreadable).
  void start();
  /// Checks the options as start() would, without binding.
  static void check(const http_view_options& options);
  /// Ends the streams and stops; safe more than once.
  void stop();
  std::uint16_t port() const noexcept;
  const std::string& host() const noexcept;
  /// Stream clients connected now.
  std::size_t streams() const noexcept;

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

}  // namespace musel
