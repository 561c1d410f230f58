// The DCM's TCP server: standalone Asio, one I/O thread, line framing with a bounded line
// and bounded unsent output per connection; the protocol itself is dcm_connection's.
#include "musel/dcm/server.hpp"

#include <fmt/format.h>

#include <sys/socket.h>

#include <asio.hpp>
#include <asio/ssl.hpp>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <thread>
#include <unordered_map>

#include "dcm/tls.hpp"

namespace musel {

namespace {
using asio::ip::tcp;

using tls_stream = asio::ssl::stream<tcp::socket&>;

std::string endpoint_text(const tcp::endpoint& e) {
  const auto a = e.address();
  return a.is_v6() ? fmt::format("[{}]:{}", a.to_string(), e.port())
                   : fmt::format("{}:{}", a.to_string(), e.port());
}

// A one-line error sent instead of the greeting (server_full, tls_required).
std::string refusal_line(std::string_view code, const std::string& message) {
  return nlohmann::json{{"type", "error"}, {"ok", false}, {"code", code}, {"message", message}}
             .dump() +
         "\n";
}

using fields = std::vector<dcm_log_field>;
std::int64_t count(std::uint64_t n) {
  return static_cast<std::int64_t>(n);
}
}  // namespace

struct dcm_server::impl {
  struct connection;

  impl(std::shared_ptr<dcm> model, dcm_server_options options)
      : d(std::move(model)), o(std::move(options)) {
    if (o.max_line == 0) throw std::invalid_argument("dcm_server: max_line must be positive");
  }

  std::shared_ptr<dcm> d;
  dcm_server_options o;
  std::optional<asio::ssl::context> tls;  // with o.tls, built by start()
  asio::io_context io;
  asio::thread_pool loads{1};  // loads off the I/O thread; joined before io goes
  tcp::acceptor acceptor{io};
  asio::steady_timer retry{io};
  asio::steady_timer grace{io};  // shutdown: the sessions' last replies, at most this long
  std::thread thread;
  std::uint16_t port = 0;

  // I/O thread only.
  std::unordered_map<connection*, std::shared_ptr<connection>> open;
  std::unordered_map<std::string, std::size_t> per_peer;  // open sessions by remote address
  // Refusals and accept failures are logged at most once a second, with how many there were.
  std::chrono::steady_clock::time_point last_refusal_log{};
  std::size_t refusals_unlogged = 0;
  std::size_t ended = 0;
  bool shutting_down = false;

  std::mutex m;  // guards started, stopped
  std::condition_variable cv;
  bool started = false;
  bool stopped = false;
  std::mutex stop_mutex;  // serialises stop()

  // One event, to both callbacks: the line as text, and as a record with its fields.
  void log(std::string_view level, std::string_view event, std::uint64_t session,
           std::string_view peer, const std::string& line, const fields& more = {}) {
    if (o.log) o.log(line);
    if (o.log_record) o.log_record(dcm_log_record{level, event, session, peer, line, more});
  }
  void log(const std::string& line) { log("info", "server", 0, "", line); }
  // Refusals, failed handshakes and accept failures: at most one line a second, with how
  // many were left out before it (the field "suppressed").
  void log_refusal(std::string_view event, std::string_view peer, const std::string& line,
                   fields more = {}, std::string_view level = "warning") {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_refusal_log < std::chrono::seconds(1)) {
      ++refusals_unlogged;
      return;
    }
    more.push_back({"suppressed", count(refusals_unlogged)});
    log(level, event, 0, peer,
        refusals_unlogged
            ? fmt::format("{} ({} more since the last such line)", line, refusals_unlogged)
            : line,
        more);
    refusals_unlogged = 0;
    last_refusal_log = now;
  }
  // How long a TLS handshake may take: the idle timeout, 10 s without one.
  std::chrono::milliseconds handshake_timeout() const {
    return o.idle_timeout.count() > 0 ? o.idle_timeout : std::chrono::milliseconds(10'000);
  }
  void accept();
  void reject(tcp::socket socket, const std::string& why, const std::string& peer);
  void closed(connection* c, bool had_session);
  void shutdown();
};

// One client: its session (inside dcm_connection), the partial line and the unsent output.
struct dcm_server::impl::connection : std::enable_shared_from_this<connection> {
  connection(impl& s, tcp::socket sock) : srv(s), socket(std::move(sock)) {
    std::error_code ec;
    const auto peer = socket.remote_endpoint(ec);
    remote = ec ? std::string("?") : endpoint_text(peer);
    peer_address = ec ? std::string("?") : peer.address().to_string();
    if (srv.tls) tls.emplace(socket, *srv.tls);
  }

  impl& srv;
  tcp::socket socket;
  std::optional<tls_stream> tls;        // over `socket`, with TLS
  std::optional<dcm_connection> proto;  // from the greeting on; reset on close: the session ends
  std::string remote;
  std::string peer_address;
  std::optional<asio::steady_timer> idle;
  std::array<char, 16 * 1024> buffer{};
  std::string line;
  bool discarding = false;  // inside a line that was too long
  std::string pending;      // replies not yet handed to the socket
  std::string sending;      // the write in flight
  bool reading = false;
  bool writing = false;
  bool finished = false;  // answered "bye": no more reading, close once written
  bool closed = false;
  bool refused = false;  // no valid token: close a little after the reply
  bool busy = false;     // this session's load runs on the worker
  bool bye_after_load = false;
  bool closed_after_write = false;  // refused before its session: closed once the line is out
  std::string backlog;              // what arrived after the load's line, handled once it is done
  std::optional<asio::steady_timer> linger;
  std::optional<asio::steady_timer> handshake;  // TLS: the plain wait, then the handshake's
  std::string client_cert;                      // TLS: the client certificate's common name
  // TLS: waiting for the first byte, in the handshake, in the session, or refused as plain.
  enum class phase { first_byte, handshake, session, refused };
  phase stage = phase::first_byte;

  template <class F>
  void with_stream(F&& f) {
    detail::with_stream(tls, socket, std::forward<F>(f));
  }

  std::uint64_t id() const { return proto ? proto->session().id() : 0; }

  void start() {
    std::error_code ec;
    socket.set_option(tcp::no_delay(true), ec);  // replies are tiny: no Nagle stalls
    if (tls)
      await_client_hello();
    else
      open_session();
  }

  // TLS: a TLS client speaks first (its ClientHello, record type 22). A plain one waits for
  // the greeting or sends a request: either way it gets one plain tls_required line.
  void await_client_hello() {
    handshake.emplace(socket.get_executor());
    handshake->expires_after(std::min(srv.o.tls_plain_wait, srv.handshake_timeout()));
    handshake->async_wait([self = shared_from_this()](std::error_code ec) {
      if (ec || self->closed || self->stage != phase::first_byte) return;
      std::error_code ignored;
      self->socket.cancel(ignored);  // the wait for the first byte
      self->refuse_plain("sent nothing: a client without TLS waiting for its greeting");
    });
    await_first_byte();
  }

  void await_first_byte() {
    socket.async_wait(tcp::socket::wait_read, [self = shared_from_this()](std::error_code ec) {
      if (self->closed || self->stage != phase::first_byte) return;
      if (ec) return;  // cancelled by the plain wait's timer, which refuses
      unsigned char first = 0;
      const ssize_t n = ::recv(self->socket.native_handle(), &first, 1, MSG_PEEK | MSG_DONTWAIT);
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR))
        return self->await_first_byte();  // woken for nothing: wait again
      if (n <= 0) {
        self->handshake->cancel();
        self->srv.log_refusal("tls_failed", self->remote,
                              fmt::format("TLS handshake with {} failed: the peer closed the "
                                          "connection before it",
                                          self->remote));
        return self->close();
      }
      if (first != 22) {
        self->handshake->cancel();
        return self->refuse_plain("its first bytes are not a TLS handshake");
      }
      self->start_handshake();
    });
  }

  void refuse_plain(const std::string& why) {
    if (closed) return;
    stage = phase::refused;
    srv.log_refusal("tls_failed", remote,
                    fmt::format("refused a connection from {} without TLS: {}", remote, why),
                    {{"reason", why}});
    // Plain text on purpose: the client speaks no TLS, and this is all it will read.
    auto text = std::make_shared<std::string>(refusal_line(
        "tls_required",
        "this DCM accepts TLS connections only: connect with TLS (musel robot --tls-ca FILE, "
        "tcp_link_options::tls)"));
    closed_after_write = true;
    asio::async_write(
        socket, asio::buffer(*text),
        [self = shared_from_this(), text](std::error_code, std::size_t) { self->close(); });
  }

  void start_handshake() {
    stage = phase::handshake;
    handshake->expires_after(srv.handshake_timeout());
    handshake->async_wait([self = shared_from_this()](std::error_code ec) {
      if (ec || self->closed || self->stage != phase::handshake) return;
      self->srv.log_refusal(
          "tls_failed", self->remote,
          fmt::format("TLS handshake with {} failed: not done within {} s", self->remote,
                      static_cast<double>(self->srv.handshake_timeout().count()) / 1000.0),
          {{"reason", std::string("timeout")}});
      self->close();
    });
    tls->async_handshake(asio::ssl::stream_base::server, [self = shared_from_this()](
                                                             std::error_code ec) {
      if (self->closed) return;
      self->handshake->cancel();
      if (ec) {
        const std::string why = detail::tls_error_text(ec, self->tls->native_handle());
        self->srv.log_refusal("tls_failed", self->remote,
                              fmt::format("TLS handshake with {} failed: {}", self->remote, why),
                              {{"reason", why}});
        return self->close();
      }
      self->client_cert = detail::peer_certificate_name(self->tls->native_handle());
      self->open_session();
    });
  }

  void open_session() {
    if (closed) return;
    stage = phase::session;
    try {
      proto.emplace(*srv.d, srv.o.allow_load, srv.o.max_line, srv.o.auth.get());
    } catch (const std::exception& e) {
      srv.log("error", "error", 0, remote, fmt::format("could not open a session: {}", e.what()));
      return close();
    }
    proto->set_load_options(srv.o.load);
    proto->set_idle_timeout(srv.o.idle_timeout);
    proto->session().set_robot(remote);  // the live view's name until a token names it
    fields more{{"tls", tls.has_value()}};
    if (!client_cert.empty()) more.push_back({"client_certificate", client_cert});
    srv.log(
        "info", "accept", id(), remote,
        fmt::format("session {} opened ({}{})", id(), remote,
                    tls ? client_cert.empty() ? ", TLS"
                                              : fmt::format(", TLS, certificate '{}'", client_cert)
                        : ""),
        more);
    queue(proto->greeting());
    if (srv.o.idle_timeout.count() > 0) {
      idle.emplace(socket.get_executor());
      arm_idle();
    }
    read();
  }

  // Restarted by every byte received; a silent session is told and closed.
  void arm_idle() {
    if (!idle || closed) return;
    idle->expires_after(srv.o.idle_timeout);
    idle->async_wait([self = shared_from_this()](std::error_code ec) {
      if (ec || self->closed || self->finished) return;
      if (self->busy) return self->arm_idle();  // waiting for its load's reply is not silence
      self->srv.log("info", "timeout", self->id(), self->remote,
                    fmt::format("session {} timed out ({}): nothing for {} s", self->id(),
                                self->remote, self->srv.o.idle_timeout.count() / 1000.0),
                    {{"idle_seconds", self->srv.o.idle_timeout.count() / 1000.0}});
      self->queue(self->proto->timed_out(self->srv.o.idle_timeout));
      self->finished = true;
      self->write();
    });
  }

  void read() {
    if (reading || finished || closed || busy) return;
    if (pending.size() + sending.size() > srv.o.max_pending_output) return;  // resumed by write
    reading = true;
    with_stream([&](auto& stream) {
      stream.async_read_some(asio::buffer(buffer),
                             [self = shared_from_this()](std::error_code ec, std::size_t n) {
                               self->reading = false;
                               if (self->closed) return;
                               if (ec) {
                                 self->close();
                                 return;
                               }
                               self->arm_idle();
                               self->consume(self->buffer.data(), n);
                               self->read();
                             });
    });
  }

  void consume(const char* p, std::size_t n) {
    if (busy) {
      backlog.append(p, n);
      return;
    }
    const std::size_t limit = srv.o.max_line;
    while (n > 0 && !finished) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', n));
      const std::size_t chunk = nl ? static_cast<std::size_t>(nl - p) : n;
      if (discarding) {
        if (nl) discarding = false;
      } else if (line.size() + chunk > limit) {
        queue(proto->line_too_long(limit));
        line.clear();
        discarding = nl == nullptr;
      } else {
        line.append(p, chunk);
        if (nl) {
          const bool known = proto->principal().has_value();
          auto handled = proto->handle_or_defer(line);
          line.clear();
          if (auto* job = std::get_if<dcm_connection::deferred>(&handled)) {
            // The rest of the input waits for the load's reply, so replies stay in order.
            backlog.assign(nl + 1, n - chunk - 1);
            start_load(std::move(job->run));
            return;
          }
          queue(std::get<std::string>(handled));
          if (!known && proto->principal()) {
            proto->session().set_robot(proto->principal()->name);
            srv.log("info", "hello", id(), remote,
                    fmt::format("session {} is {} '{}'", id(), to_string(proto->principal()->role),
                                proto->principal()->name),
                    {{"name", proto->principal()->name},
                     {"role", std::string(to_string(proto->principal()->role))}});
          }
          if (proto->refused()) {
            refused = true;
            srv.log("warning", "unauthorized", id(), remote,
                    fmt::format("session {} refused ({}): no valid token", id(),
                                remote));  // never the token itself
          }
          if (proto->closing()) finished = true;
        }
      }
      if (!nl) break;
      p = nl + 1;
      n -= chunk + 1;
    }
  }

  void start_load(std::function<dcm_load_result()> run) {
    busy = true;
    asio::post(srv.loads, [self = shared_from_this(), run = std::move(run)] {
      dcm_load_result r = run();
      asio::post(self->srv.io, [self, r = std::move(r)] { self->loaded(r); });
    });
  }

  void loaded(const dcm_load_result& r) {
    if (closed) return;
    srv.log(r.ok ? "info" : "warning", r.ok ? "load" : "load_failed", id(), remote,
            fmt::format("session {}: {}", id(), r.log),
            r.ok ? fields{{"generation", count(r.generation)}}
                 : fields{{"code", std::string(to_string(r.code))}});
    busy = false;
    queue(proto->finish(r));
    if (bye_after_load) {
      backlog.clear();
      goodbye();
      return;
    }
    std::string rest;
    rest.swap(backlog);
    consume(rest.data(), rest.size());
    read();
  }

  void queue(const std::string& reply) {
    pending += reply;
    pending += '\n';
    write();
  }

  void write() {
    if (writing || closed) return;
    if (pending.empty()) {
      if (finished && refused && !linger) {
        linger.emplace(socket.get_executor());
        linger->expires_after(srv.o.unauthorized_delay);
        linger->async_wait([self = shared_from_this()](std::error_code) { self->close(); });
      } else if (finished && !refused) {
        close();
      }
      return;
    }
    sending.swap(pending);
    pending.clear();
    writing = true;
    with_stream([&](auto& stream) {
      asio::async_write(stream, asio::buffer(sending),
                        [self = shared_from_this()](std::error_code ec, std::size_t) {
                          self->writing = false;
                          if (self->closed) return;
                          if (ec) {
                            self->close();
                            return;
                          }
                          self->sending.clear();
                          self->write();
                          self->read();
                        });
    });
  }

  // The server stops: the replies already due, then shutting_down, then the close (a session
  // waiting for its load gets the load's reply first, if it comes within the grace).
  void goodbye() {
    if (closed || finished || closed_after_write) return;
    if (!proto) return close();  // still in its TLS handshake
    if (busy) {
      bye_after_load = true;
      return;
    }
    queue(proto->shutting_down());
    finished = true;
    write();
  }

  void close() {
    if (closed) return;
    closed = true;
    if (linger) linger->cancel();
    if (idle) idle->cancel();
    if (handshake) handshake->cancel();
    std::error_code ec;
    socket.shutdown(tcp::socket::shutdown_both, ec);
    socket.close(ec);
    const bool had_session = proto.has_value();
    if (had_session) {
      const dcm_session_stats s = proto->session().stats();
      proto.reset();
      srv.log("info", "close", s.session, remote,
              fmt::format("session {} closed ({}): {} events, {} decisions, {} errors", s.session,
                          remote, s.counts.events, s.counts.decisions, s.counts.errors),
              {{"events", count(s.counts.events)},
               {"decisions", count(s.counts.decisions)},
               {"errors", count(s.counts.errors)}});
    }
    srv.closed(this, had_session);  // may destroy *this once the handlers in flight have run
  }
};

void dcm_server::impl::accept() {
  acceptor.async_accept([this](std::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || !acceptor.is_open()) return;
    if (ec) {
      // Out of descriptors, say: wait a little instead of spinning on the failure.
      log_refusal("accept_failed", "", fmt::format("accept failed: {}", ec.message()),
                  {{"reason", ec.message()}}, "error");
      retry.expires_after(std::chrono::milliseconds(100));
      retry.async_wait([this](std::error_code e) {
        if (!e && acceptor.is_open()) accept();
      });
      return;
    }
    std::error_code peer_ec;
    const auto peer = socket.remote_endpoint(peer_ec);
    const std::string address = peer_ec ? std::string("?") : peer.address().to_string();
    const std::string remote = peer_ec ? std::string("?") : endpoint_text(peer);
    // Connections in their TLS handshake count: a flood of handshakes meets the same limits.
    if (open.size() >= o.max_sessions) {
      reject(std::move(socket), fmt::format("the server has {} sessions, its limit", open.size()),
             remote);
    } else if (o.max_sessions_per_peer != 0 && per_peer[address] >= o.max_sessions_per_peer) {
      reject(std::move(socket),
             fmt::format("{} has {} sessions open here, the limit per address", address,
                         per_peer[address]),
             remote);
    } else {
      try {
        auto c = std::make_shared<connection>(*this, std::move(socket));
        open.emplace(c.get(), c);
        ++per_peer[c->peer_address];
        c->start();
      } catch (const std::exception& e) {
        log("error", "error", 0, remote, fmt::format("could not open a session: {}", e.what()));
      }
    }
    accept();
  });
}

namespace {
// A connection refused for a limit: its one line (through TLS after a bounded handshake, on a
// TLS port), then the close.
struct rejected : std::enable_shared_from_this<rejected> {
  rejected(tcp::socket s, asio::ssl::context* ctx, std::string line)
      : socket(std::move(s)), timer(socket.get_executor()), text(std::move(line)) {
    if (ctx) tls.emplace(socket, *ctx);
  }
  tcp::socket socket;
  std::optional<tls_stream> tls;
  asio::steady_timer timer;
  std::string text;

  void start(std::chrono::milliseconds handshake_timeout) {
    if (!tls) return send();
    timer.expires_after(handshake_timeout);
    timer.async_wait([self = shared_from_this()](std::error_code ec) {
      if (!ec) self->close();
    });
    tls->async_handshake(asio::ssl::stream_base::server,
                         [self = shared_from_this()](std::error_code ec) {
                           self->timer.cancel();
                           if (ec) return self->close();
                           self->send();
                         });
  }
  void send() {
    auto done = [self = shared_from_this()](std::error_code, std::size_t) { self->close(); };
    if (tls)
      asio::async_write(*tls, asio::buffer(text), done);
    else
      asio::async_write(socket, asio::buffer(text), done);
  }
  void close() {
    std::error_code ec;
    timer.cancel();
    socket.shutdown(tcp::socket::shutdown_both, ec);
    socket.close(ec);
  }
};
}  // namespace

void dcm_server::impl::reject(tcp::socket socket, const std::string& why, const std::string& peer) {
  log_refusal("refuse", peer, fmt::format("refused a connection: {}", why),
              {{"code", std::string("server_full")}, {"reason", why}});
  auto r = std::make_shared<rejected>(std::move(socket), tls ? &*tls : nullptr,
                                      refusal_line("server_full", why));
  r->start(handshake_timeout());
}

void dcm_server::impl::closed(connection* c, bool had_session) {
  auto it = open.find(c);
  if (it == open.end()) return;
  // Keep the connection alive until this call returns: the caller is one of its methods.
  std::shared_ptr<connection> keep = std::move(it->second);
  open.erase(it);
  if (auto p = per_peer.find(keep->peer_address); p != per_peer.end() && --p->second == 0)
    per_peer.erase(p);
  if (had_session) ++ended;                           // a failed TLS handshake is no session
  if (shutting_down && open.empty()) grace.cancel();  // every session said goodbye in time
  if (o.stop_after_sessions != 0 && ended >= o.stop_after_sessions && !shutting_down) {
    log("info", "shutdown", 0, "", fmt::format("{} sessions ended: stopping", ended),
        {{"reason", std::string("sessions")}, {"sessions_ended", count(ended)}});
    asio::post(io, [this] { shutdown(); });
  }
  asio::post(io, [keep] {});  // released after the handlers queued before it
}

void dcm_server::impl::shutdown() {
  if (shutting_down) return;
  shutting_down = true;
  std::error_code ec;
  acceptor.close(ec);
  retry.cancel();
  log("info", "shutdown", 0, "",
      fmt::format("stopping: {} connections open, told shutting_down", open.size()),
      {{"open", count(open.size())}});
  if (open.empty()) return;
  std::vector<std::shared_ptr<connection>> all;
  for (auto& [p, c] : open) all.push_back(c);
  for (auto& c : all) c->goodbye();
  if (open.empty()) return;  // all closed at once (connections still in their TLS handshake)
  grace.expires_after(o.shutdown_grace);
  grace.async_wait([this](std::error_code e) {
    if (e) return;
    std::vector<std::shared_ptr<connection>> left;
    for (auto& [p, c] : open) left.push_back(c);
    if (!left.empty())
      log("warning", "shutdown", 0, "",
          fmt::format("closing {} sessions that did not finish in time", left.size()),
          {{"closed_late", count(left.size())}});
    for (auto& c : left) c->close();
  });
}

dcm_server::dcm_server(dcm_server_config config, dcm_server_options options)
    : dcm_server(std::make_shared<dcm>(std::move(config)), std::move(options)) {}

dcm_server::dcm_server(std::shared_ptr<dcm> d, dcm_server_options options) {
  if (!d) throw std::invalid_argument("dcm_server: no dcm");
  impl_ = std::make_unique<impl>(std::move(d), std::move(options));
}

dcm_server::~dcm_server() {
  stop();
}

namespace {
std::string listen_text(const dcm_server_options& o) {
  return o.host.find(':') != std::string::npos ? fmt::format("[{}]:{}", o.host, o.port)
                                               : fmt::format("{}:{}", o.host, o.port);
}

// The address to bind, resolved, and refused beyond loopback without tokens.
tcp::endpoint listen_endpoint(const dcm_server_options& o, asio::io_context& io) {
  const std::string where = listen_text(o);
  std::error_code ec;
  tcp::endpoint endpoint;
  const asio::ip::address address = asio::ip::make_address(o.host, ec);
  if (!ec) {
    endpoint = tcp::endpoint(address, o.port);
  } else {
    tcp::resolver resolver(io);
    auto results = resolver.resolve(o.host, std::to_string(o.port),
                                    tcp::resolver::passive | tcp::resolver::numeric_service, ec);
    if (ec || results.empty())
      throw std::runtime_error(fmt::format("cannot listen on {}: cannot resolve '{}': {}", where,
                                           o.host, ec ? ec.message() : "no address"));
    endpoint = results.begin()->endpoint();
  }
  if (!o.auth && !endpoint.address().is_loopback())
    throw std::runtime_error(fmt::format(
        "refusing to listen on {} without --auth: anyone who can reach it could drive the "
        "robots and change their supervisor; give --auth FILE (docs/deployment.md) or listen "
        "on 127.0.0.1",
        where));
  return endpoint;
}
}  // namespace

void dcm_server::check(const dcm_server_options& options) {
  asio::io_context io;
  listen_endpoint(options, io);
  if (!options.load.folder.empty() && !std::filesystem::is_directory(options.load.folder))
    throw std::runtime_error(
        fmt::format("--supervisors {}: not a folder", options.load.folder.string()));
  if (options.tls.enabled())
    detail::server_tls_context(options.tls);
  else if (!options.tls.client_ca_file.empty())
    throw std::runtime_error("--tls-client-ca needs --tls-cert FILE and --tls-key FILE");
}

void dcm_server::start() {
  impl& s = *impl_;
  {
    std::lock_guard lock(s.m);
    if (s.started) throw std::logic_error("dcm_server::start called twice");
  }
  const std::string where = listen_text(s.o);
  const tcp::endpoint endpoint = listen_endpoint(s.o, s.io);
  if (s.o.tls.enabled())
    s.tls.emplace(detail::server_tls_context(s.o.tls));
  else if (!s.o.tls.client_ca_file.empty())
    throw std::runtime_error("--tls-client-ca needs --tls-cert FILE and --tls-key FILE");
  std::error_code ec;
  auto fail = [&](std::error_code e) {
    std::error_code ignored;
    s.acceptor.close(ignored);
    throw std::runtime_error(fmt::format("cannot listen on {}: {}", where, e.message()));
  };
  s.acceptor.open(endpoint.protocol(), ec);
  if (ec) fail(ec);
  // Lets a restarted server bind while old connections linger in TIME_WAIT; it does not let
  // two servers listen on one port.
  s.acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
  if (ec) fail(ec);
  s.acceptor.bind(endpoint, ec);
  if (ec) fail(ec);
  s.acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) fail(ec);
  s.port = s.acceptor.local_endpoint(ec).port();
  s.accept();
  {
    std::lock_guard lock(s.m);
    s.started = true;
  }
  s.thread = std::thread([&s] {
    for (;;) {
      try {
        s.io.run();
        break;
      } catch (const std::exception& e) {
        // A throwing log callback, or out of memory: keep serving the other sessions.
        try {
          s.log("error", "error", 0, "", std::string("error: ") + e.what());
        } catch (...) {
        }
      }
    }
    std::lock_guard lock(s.m);
    s.stopped = true;
    s.cv.notify_all();
  });
}

void dcm_server::stop() {
  impl& s = *impl_;
  std::lock_guard stop_lock(s.stop_mutex);
  if (!s.thread.joinable()) return;
  asio::post(s.io, [&s] { s.shutdown(); });
  s.thread.join();
}

void dcm_server::wait() {
  impl& s = *impl_;
  std::unique_lock lock(s.m);
  s.cv.wait(lock, [&] { return !s.started || s.stopped; });
}

bool dcm_server::wait_for(std::chrono::milliseconds timeout) {
  impl& s = *impl_;
  std::unique_lock lock(s.m);
  return s.cv.wait_for(lock, timeout, [&] { return !s.started || s.stopped; });
}

std::uint16_t dcm_server::port() const noexcept {
  return impl_->port;
}

const std::string& dcm_server::host() const noexcept {
  return impl_->o.host;
}

dcm& dcm_server::model() noexcept {
  return *impl_->d;
}

}  // namespace musel
