// tcp_link: blocking request/reply over Asio with deadlines. Each operation runs the link's
// own io_context until it completes or the deadline passes; on a timeout the socket is closed
// and the aborted handler is run before returning, so no handler outlives its operation.
#include "musel/dcm/client.hpp"

#include <poll.h>
#include <sys/socket.h>

#include <cerrno>

#include <fmt/format.h>

#include <asio.hpp>
#include <asio/ssl.hpp>
#include <nlohmann/json.hpp>
#include <optional>

#include "dcm/tls.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/error.hpp"

namespace musel {

namespace {
using asio::ip::tcp;
using json = nlohmann::json;

std::optional<std::uint64_t> unsigned_of(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number_unsigned()) return std::nullopt;
  return it->get<std::uint64_t>();
}

std::string string_of(const json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}
}  // namespace

struct tcp_link::impl {
  std::string host;
  std::uint16_t port;
  tcp_link_options o;
  asio::io_context io;
  tcp::socket socket{io};
  std::optional<asio::ssl::context> tls_context;       // with o.tls
  std::optional<asio::ssl::stream<tcp::socket&>> tls;  // over `socket`, per connection

  template <class F>
  void with_stream(F&& f) {
    detail::with_stream(tls, socket, std::forward<F>(f));
  }
  std::string buffer;  // bytes read past the last line
  std::string greeting;
  // The server's idle timeout (0: none) and the last request: probe() pings a quiet link.
  std::chrono::milliseconds idle_timeout{0};
  std::chrono::steady_clock::time_point last_sent{};
  std::uint64_t session = 0;
  std::uint64_t next_id = 1;
  bool open = false;

  [[noreturn]] void fail(const std::string& what) {
    drop();
    throw dcm_unavailable(fmt::format("DCM at {}:{}: {}", host, port, what));
  }

  void drop() {
    std::error_code ec;
    socket.shutdown(tcp::socket::shutdown_both, ec);
    socket.close(ec);
    open = false;
    buffer.clear();
  }

  // TLS: the handshake, the server's certificate checked against the CA and the name.
  void handshake() {
    tls.emplace(socket, *tls_context);
    const std::string& name = o.tls->server_name.empty() ? host : o.tls->server_name;
    SSL* ssl = tls->native_handle();
    std::error_code ec;
    const auto address = asio::ip::make_address(name, ec);
    X509_VERIFY_PARAM* param = SSL_get0_param(ssl);
    X509_VERIFY_PARAM_set_hostflags(param, X509_CHECK_FLAG_NO_PARTIAL_WILDCARDS);
    if (!ec) {
      X509_VERIFY_PARAM_set1_ip_asc(param, address.to_string().c_str());
    } else {
      X509_VERIFY_PARAM_set1_host(param, name.c_str(), name.size());
      SSL_set_tlsext_host_name(ssl, name.c_str());
    }
    bool done = false;
    std::error_code result;
    tls->async_handshake(asio::ssl::stream_base::client, [&](std::error_code e) {
      result = e;
      done = true;
    });
    run(done, o.connect_timeout, "the TLS handshake");
    if (result) {
      std::string why = detail::tls_error_text(result, ssl);
      const long verify = SSL_get_verify_result(ssl);
      if (verify == X509_V_ERR_HOSTNAME_MISMATCH || verify == X509_V_ERR_IP_ADDRESS_MISMATCH)
        why += fmt::format(" (the DCM's certificate does not name '{}')", name);
      else if (verify != X509_V_OK)
        why += fmt::format(" (is {} the CA that signed the DCM's certificate?)",
                           o.tls->ca_file.string());
      else if (why.find("wrong version number") != std::string::npos ||
               why.find("packet length too long") != std::string::npos ||
               why.find("record layer failure") != std::string::npos)
        why += " (does the DCM serve TLS? it answered in plain text)";
      fail(fmt::format("TLS handshake failed: {}", why));
    }
  }

  // Runs the io_context until `done` or the timeout; on a timeout closes the socket and lets
  // the aborted handler run.
  void run(const bool& done, std::chrono::milliseconds timeout, const char* what) {
    io.restart();
    io.run_for(timeout);
    if (!done) {
      std::error_code ec;
      socket.close(ec);
      io.restart();
      io.run();
      fail(fmt::format("no answer within {} ms ({})", timeout.count(), what));
    }
  }

  void connect() {
    drop();
    tcp::resolver resolver(io);
    std::error_code ec;
    auto endpoints = resolver.resolve(host, std::to_string(port), ec);
    if (ec) fail(fmt::format("cannot resolve '{}': {}", host, ec.message()));
    bool done = false;
    std::error_code result;
    tls.reset();
    socket = tcp::socket(io);
    asio::async_connect(socket, endpoints, [&](std::error_code e, const tcp::endpoint&) {
      result = e;
      done = true;
    });
    run(done, o.connect_timeout, "connecting");
    if (result) fail(fmt::format("cannot connect: {}", result.message()));
    socket.set_option(tcp::no_delay(true), ec);
    open = true;
    if (tls_context) handshake();
    greeting = read_line(o.connect_timeout);
    json hello = json::parse(greeting, nullptr, false);
    if (hello.is_discarded() || !hello.is_object())
      fail("the server did not greet with a hello line (not a DCM?)");
    if (string_of(hello, "type") == "error")
      fail(fmt::format("refused: {}", string_of(hello, "message")));
    if (string_of(hello, "type") != "hello")
      fail("the server did not greet with a hello line (not a DCM?)");
    if (auto it = hello.find("protocol");
        it == hello.end() || !it->is_number_integer() || *it != dcm_protocol_version)
      fail(fmt::format("the DCM speaks protocol {}; this client speaks protocol {}",
                       it == hello.end() ? std::string("(none)") : it->dump(),
                       dcm_protocol_version));
    if (string_of(hello, "auth") == "required") {
      if (o.token.empty())
        fail("the DCM needs a token (musel robot --token-file FILE, or MUSEL_TOKEN)");
      send(json{{"type", "hello"}, {"protocol", dcm_protocol_version}, {"token", o.token}}.dump());
      greeting = read_line(o.connect_timeout);
      hello = json::parse(greeting, nullptr, false);
      if (hello.is_discarded() || !hello.is_object() || string_of(hello, "type") != "hello")
        fail(fmt::format("the DCM refused the token: {}",
                         hello.is_object() ? string_of(hello, "message") : greeting));
    }
    session = unsigned_of(hello, "session").value_or(0);
    idle_timeout = std::chrono::milliseconds(0);
    if (auto it = hello.find("idle_timeout"); it != hello.end() && it->is_number())
      idle_timeout = std::chrono::milliseconds(static_cast<long long>(it->get<double>() * 1000.0));
    last_sent = std::chrono::steady_clock::now();
    next_id = 1;
  }

  void send(std::string_view line) {
    if (!open) fail("the link is closed");
    last_sent = std::chrono::steady_clock::now();
    std::string data;
    data.reserve(line.size() + 1);
    data.append(line);
    data.push_back('\n');
    bool done = false;
    std::error_code result;
    with_stream([&](auto& stream) {
      asio::async_write(stream, asio::buffer(data), [&](std::error_code e, std::size_t) {
        result = e;
        done = true;
      });
    });
    run(done, o.timeout, "sending");
    if (result) fail(fmt::format("cannot send: {}", result.message()));
  }

  std::string read_line(std::chrono::milliseconds timeout) {
    if (!open) fail("the link is closed");
    bool done = false;
    std::error_code result;
    std::size_t n = 0;
    with_stream([&](auto& stream) {
      asio::async_read_until(stream, asio::dynamic_buffer(buffer, o.max_line), '\n',
                             [&](std::error_code e, std::size_t k) {
                               result = e;
                               n = k;
                               done = true;
                             });
    });
    run(done, timeout, "reading");
    if (result == asio::error::eof || result == asio::ssl::error::stream_truncated)
      fail("the server closed the connection");
    if (result == asio::error::not_found)
      fail(fmt::format("a line from the server exceeds {} bytes", o.max_line));
    if (result && tls && result.category() == asio::error::get_ssl_category()) {
      // The server's alert after the handshake (TLS 1.3 checks the client's certificate then).
      std::string why = detail::tls_error_text(result, nullptr);
      if (why.find("certificate required") != std::string::npos)
        why += " (the DCM asks for a client certificate: give --tls-cert FILE --tls-key FILE)";
      else if (why.find("unknown ca") != std::string::npos ||
               why.find("bad certificate") != std::string::npos)
        why +=
            " (the DCM does not accept this client certificate: is it signed by its "
            "--tls-client-ca?)";
      fail(fmt::format("TLS: the DCM refused the connection: {}", why));
    }
    if (result) fail(fmt::format("cannot read: {}", result.message()));
    std::string line = buffer.substr(0, n - 1);
    buffer.erase(0, n);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    return line;
  }
};

tcp_link::tcp_link(std::string host, std::uint16_t port, tcp_link_options options)
    : impl_(std::make_unique<impl>()) {
  impl_->host = std::move(host);
  impl_->port = port;
  impl_->o = options;
  if (impl_->o.tls) impl_->tls_context.emplace(detail::client_tls_context(*impl_->o.tls));
  impl_->connect();
}

tcp_link::~tcp_link() {
  impl_->drop();
}

const std::string& tcp_link::greeting() const noexcept {
  return impl_->greeting;
}

std::uint64_t tcp_link::session() const noexcept {
  return impl_->session;
}

bool tcp_link::probe() {
  if (!impl_->open) return false;
  pollfd p{};
  p.fd = impl_->socket.native_handle();
  p.events = POLLIN | POLLRDHUP;
  if (::poll(&p, 1, 0) < 0) return true;  // EINTR and the like: no news
  bool gone = (p.revents & (POLLHUP | POLLERR | POLLRDHUP | POLLNVAL)) != 0;
  if (!gone && (p.revents & POLLIN)) {
    char c;
    const ssize_t n = ::recv(p.fd, &c, 1, MSG_PEEK | MSG_DONTWAIT);
    gone = n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR);
  }
  if (gone) {
    impl_->drop();
    return false;
  }
  // Keep a quiet session (a robot searching for minutes) from the server's idle timeout.
  if (impl_->idle_timeout.count() > 0 &&
      std::chrono::steady_clock::now() - impl_->last_sent > impl_->idle_timeout / 3) {
    try {
      const json pong = json::parse(request(R"({"type":"ping"})"), nullptr, false);
      if (!pong.is_object() || string_of(pong, "type") != "pong") impl_->drop();
    } catch (const dcm_unavailable&) {
      return false;
    }
  }
  return impl_->open;
}

bool tcp_link::connected() const noexcept {
  return impl_->open;
}

void tcp_link::send_line(std::string_view line) {
  impl_->send(line);
}

std::string tcp_link::read_line() {
  return impl_->read_line(impl_->o.timeout);
}

std::string tcp_link::request(std::string_view line) {
  impl_->send(line);
  return impl_->read_line(impl_->o.timeout);
}

void tcp_link::close() {
  if (!impl_->open) return;
  try {
    impl_->send(R"({"type":"bye"})");
    impl_->read_line(std::chrono::milliseconds(1000));
  } catch (const dcm_unavailable&) {
    // Already gone: nothing to say goodbye to.
  }
  impl_->drop();
}

void tcp_link::reconnect() {
  impl_->connect();
}

dcm_reply tcp_link::call(std::string line) {
  impl& s = *impl_;
  const std::uint64_t id = s.next_id++;
  // The request's id makes replies to earlier raw lines (send_line without read_line)
  // recognisable: they are skipped.
  line.insert(line.size() - 1, fmt::format(R"(,"id":{})", id));
  s.send(line);
  const auto deadline = std::chrono::steady_clock::now() + s.o.timeout;
  for (;;) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) s.fail("no reply within the timeout");
    const std::string text = s.read_line(left);
    const json j = json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) s.fail("the server sent a line that is not JSON");
    if (unsigned_of(j, "id") != id) continue;
    const std::string type = string_of(j, "type");
    if (type != "state" && type != "error")
      s.fail(fmt::format("unexpected reply of type '{}'", type));
    dcm_reply r;
    r.ok = type == "state";
    r.error = string_of(j, "code");
    r.message = string_of(j, "message");
    r.plant_state = unsigned_of(j, "state").value_or(0);
    r.state_name = string_of(j, "state_name");
    if (auto q = unsigned_of(j, "supervisor_state")) r.supervisor_state = *q;
    if (auto it = j.find("enabled"); it != j.end() && it->is_array())
      for (const auto& e : *it)
        if (e.is_string()) r.enabled.push_back(e.get<std::string>());
    if (auto it = j.find("decision"); it != j.end() && it->is_string())
      r.decision = it->get<std::string>();
    return r;
  }
}

namespace {
json offer_json(std::span<const std::string> offered) {
  json a = json::array();
  for (const auto& o : offered) a.push_back(o);
  return a;
}

// Names come from the robot's own code, but dump() would throw on invalid UTF-8: replace.
std::string dump(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}
}  // namespace

dcm_reply tcp_link::reset(std::uint64_t seed) {
  return call(dump(json{{"type", "reset"}, {"seed", seed}}));
}

void tcp_link::pose(const dcm_pose& where) {
  pose_ = where;
}

dcm_reply tcp_link::report(std::string_view event, std::span<const std::string> offered) {
  json j{{"type", "event"}, {"event", std::string(event)}};
  if (!offered.empty()) j["offered"] = offer_json(offered);
  if (pose_) j["pose"] = {{"x", pose_->x}, {"y", pose_->y}, {"angle", pose_->angle}};
  pose_.reset();
  return call(dump(j));
}

dcm_reply tcp_link::decide(std::span<const std::string> offered) {
  json j{{"type", "decide"}};
  if (!offered.empty()) j["offered"] = offer_json(offered);
  if (pose_) j["pose"] = {{"x", pose_->x}, {"y", pose_->y}, {"angle", pose_->angle}};
  pose_.reset();
  return call(dump(j));
}

namespace {
dcm_load_reply loaded_reply(const std::string& line, const std::string& what) {
  const nlohmann::json reply = nlohmann::json::parse(line, nullptr, false);
  if (reply.is_discarded() || !reply.is_object())
    throw dcm_unavailable("the DCM's answer to load is not a JSON object");
  if (reply.value("type", "") != "loaded")
    throw model_error(fmt::format("the DCM did not load {}: {}", what,
                                  reply.value("message", std::string("no message"))));
  dcm_load_reply r;
  r.supervisor = reply.value("supervisor", "");
  r.generation = reply.value("generation", std::uint64_t{0});
  return r;
}
}  // namespace

dcm_load_reply tcp_link::load(const std::string& name) {
  return loaded_reply(request(nlohmann::json{{"type", "load"}, {"supervisor", name}}.dump()), name);
}

dcm_load_reply tcp_link::load_inline(const std::string& text, const std::string& name) {
  nlohmann::json j{{"type", "load"}, {"inline", text}};
  if (!name.empty()) j["name"] = name;
  return loaded_reply(request(j.dump()), name.empty() ? "an inline supervisor" : name);
}

nlohmann::json tcp_link::adaptation(bool per_state) {
  nlohmann::json reply = nlohmann::json::parse(
      request(nlohmann::json{{"type", "adaptation"}, {"states", per_state}}.dump()), nullptr,
      false);
  if (reply.is_discarded() || !reply.is_object())
    throw dcm_unavailable("the DCM's answer to adaptation is not a JSON object");
  if (reply.value("type", "") != "adaptation")
    throw model_error(fmt::format("the DCM did not report its adaptation: {}",
                                  reply.value("message", std::string("no message"))));
  return reply;
}

}  // namespace musel
