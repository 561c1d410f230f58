// The DCM's TCP server: standalone Asio, one I/O thread, line framing with a bounded line
// and bounded unsent output per connection; the protocol itself is dcm_connection's.
#include "musel/dcm/server.hpp"

#include <fmt/format.h>

#include <asio.hpp>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <thread>
#include <unordered_map>

namespace musel {

namespace {
using asio::ip::tcp;

std::string endpoint_text(const tcp::endpoint& e) {
  const auto a = e.address();
  return a.is_v6() ? fmt::format("[{}]:{}", a.to_string(), e.port())
                   : fmt::format("{}:{}", a.to_string(), e.port());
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

  void log(const std::string& line) {
    if (o.log) o.log(line);
  }
  void log_refusal(const std::string& line) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last_refusal_log < std::chrono::seconds(1)) {
      ++refusals_unlogged;
      return;
    }
    log(refusals_unlogged
            ? fmt::format("{} ({} more since the last such line)", line, refusals_unlogged)
            : line);
    refusals_unlogged = 0;
    last_refusal_log = now;
  }
  void accept();
  void reject(tcp::socket socket, const std::string& why);
  void closed(connection* c);
  void shutdown();
};

// One client: its session (inside dcm_connection), the partial line and the unsent output.
struct dcm_server::impl::connection : std::enable_shared_from_this<connection> {
  connection(impl& s, tcp::socket sock) : srv(s), socket(std::move(sock)) {
    std::error_code ec;
    const auto peer = socket.remote_endpoint(ec);
    remote = ec ? std::string("?") : endpoint_text(peer);
    peer_address = ec ? std::string("?") : peer.address().to_string();
    proto.emplace(*srv.d, srv.o.allow_load, srv.o.max_line, srv.o.auth.get());
    proto->set_load_options(srv.o.load);
    proto->set_idle_timeout(srv.o.idle_timeout);
  }

  impl& srv;
  tcp::socket socket;
  std::optional<dcm_connection> proto;  // reset on close: the session ends at once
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
  std::string backlog;  // what arrived after the load's line, handled once it is done
  std::optional<asio::steady_timer> linger;

  void start() {
    std::error_code ec;
    socket.set_option(tcp::no_delay(true), ec);  // replies are tiny: no Nagle stalls
    srv.log(fmt::format("session {} opened ({})", proto->session().id(), remote));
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
      self->srv.log(fmt::format("session {} timed out ({}): nothing for {} s",
                                self->proto->session().id(), self->remote,
                                self->srv.o.idle_timeout.count() / 1000.0));
      self->queue(self->proto->timed_out(self->srv.o.idle_timeout));
      self->finished = true;
      self->write();
    });
  }

  void read() {
    if (reading || finished || closed || busy) return;
    if (pending.size() + sending.size() > srv.o.max_pending_output) return;  // resumed by write
    reading = true;
    socket.async_read_some(asio::buffer(buffer),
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
          if (!known && proto->principal())
            srv.log(fmt::format("session {} is {} '{}'", proto->session().id(),
                                to_string(proto->principal()->role), proto->principal()->name));
          if (proto->refused()) {
            refused = true;
            srv.log(fmt::format("session {} refused ({}): no valid token", proto->session().id(),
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
    srv.log(fmt::format("session {}: {}", proto->session().id(), r.log));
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
    asio::async_write(socket, asio::buffer(sending),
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
  }

  // The server stops: the replies already due, then shutting_down, then the close (a session
  // waiting for its load gets the load's reply first, if it comes within the grace).
  void goodbye() {
    if (closed || finished) return;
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
    std::error_code ec;
    socket.shutdown(tcp::socket::shutdown_both, ec);
    socket.close(ec);
    const dcm_session_stats s = proto->session().stats();
    proto.reset();
    srv.log(fmt::format("session {} closed ({}): {} events, {} decisions, {} errors", s.session,
                        remote, s.counts.events, s.counts.decisions, s.counts.errors));
    srv.closed(this);  // may destroy *this once the handlers in flight have run
  }
};

void dcm_server::impl::accept() {
  acceptor.async_accept([this](std::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || !acceptor.is_open()) return;
    if (ec) {
      // Out of descriptors, say: wait a little instead of spinning on the failure.
      log_refusal(fmt::format("accept failed: {}", ec.message()));
      retry.expires_after(std::chrono::milliseconds(100));
      retry.async_wait([this](std::error_code e) {
        if (!e && acceptor.is_open()) accept();
      });
      return;
    }
    std::error_code peer_ec;
    const auto peer = socket.remote_endpoint(peer_ec);
    const std::string address = peer_ec ? std::string("?") : peer.address().to_string();
    if (open.size() >= o.max_sessions) {
      reject(std::move(socket), fmt::format("the server has {} sessions, its limit", open.size()));
    } else if (o.max_sessions_per_peer != 0 && per_peer[address] >= o.max_sessions_per_peer) {
      reject(std::move(socket), fmt::format("{} has {} sessions open here, the limit per address",
                                            address, per_peer[address]));
    } else {
      try {
        auto c = std::make_shared<connection>(*this, std::move(socket));
        open.emplace(c.get(), c);
        ++per_peer[c->peer_address];
        c->start();
      } catch (const std::exception& e) {
        log(fmt::format("could not open a session: {}", e.what()));
      }
    }
    accept();
  });
}

void dcm_server::impl::reject(tcp::socket socket, const std::string& why) {
  auto s = std::make_shared<tcp::socket>(std::move(socket));
  auto text = std::make_shared<std::string>(
      nlohmann::json{{"type", "error"}, {"ok", false}, {"code", "server_full"}, {"message", why}}
          .dump() +
      "\n");
  log_refusal(fmt::format("refused a connection: {}", why));
  asio::async_write(*s, asio::buffer(*text), [s, text](std::error_code, std::size_t) {
    std::error_code ec;
    s->shutdown(tcp::socket::shutdown_both, ec);
    s->close(ec);
  });
}

void dcm_server::impl::closed(connection* c) {
  auto it = open.find(c);
  if (it == open.end()) return;
  // Keep the connection alive until this call returns: the caller is one of its methods.
  std::shared_ptr<connection> keep = std::move(it->second);
  open.erase(it);
  if (auto p = per_peer.find(keep->peer_address); p != per_peer.end() && --p->second == 0)
    per_peer.erase(p);
  ++ended;
  if (shutting_down && open.empty()) grace.cancel();  // every session said goodbye in time
  if (o.stop_after_sessions != 0 && ended >= o.stop_after_sessions && !shutting_down) {
    log(fmt::format("{} sessions ended: stopping", ended));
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
  if (open.empty()) return;
  std::vector<std::shared_ptr<connection>> all;
  for (auto& [p, c] : open) all.push_back(c);
  for (auto& c : all) c->goodbye();
  grace.expires_after(o.shutdown_grace);
  grace.async_wait([this](std::error_code e) {
    if (e) return;
    std::vector<std::shared_ptr<connection>> left;
    for (auto& [p, c] : open) left.push_back(c);
    if (!left.empty())
      log(fmt::format("closing {} sessions that did not finish in time", left.size()));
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
}

void dcm_server::start() {
  impl& s = *impl_;
  {
    std::lock_guard lock(s.m);
    if (s.started) throw std::logic_error("dcm_server::start called twice");
  }
  const std::string where = listen_text(s.o);
  const tcp::endpoint endpoint = listen_endpoint(s.o, s.io);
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
          if (s.o.log) s.o.log(std::string("error: ") + e.what());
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
