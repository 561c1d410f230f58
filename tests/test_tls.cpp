// TLS for the DCM (docs/deployment.md, "TLS"): a whole fleet's missions over TLS equal the
// missions in process; a client with the wrong CA, for another name, without TLS or without a
// client certificate is refused with a clear error; garbage on a TLS port closes only that
// connection; --check validates the files. The certificates are made at test time
// (support/tls_certs.hpp).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>
#include <vector>

#include "musel/dcm/auth.hpp"
#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/robot/testbed/testbed.hpp"
#include "support/models.hpp"
#include "support/process.hpp"
#include "support/robot.hpp"
#include "support/tls_certs.hpp"

namespace musel {
namespace {

using namespace fixtures;
using namespace std::chrono_literals;
using json = nlohmann::json;

dcm_server_config robot_dcm() {
  dcm_server_config c;
  c.plant = costed_robot_plant();
  c.decide = decide_mode::sample;
  return c;
}

// The files, made once per test process in its scratch folder.
const test_pki& pki() {
  static const test_pki p = [] {
    const auto dir = std::filesystem::path(MUSEL_BINARY_DIR) / "test-scratch" /
                     ("tls-pki-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return make_test_pki(dir);
  }();
  return p;
}

dcm_tls_options server_tls(bool client_certificates = false) {
  dcm_tls_options t;
  t.cert_file = pki().server_cert;
  t.key_file = pki().server_key;
  if (client_certificates) t.client_ca_file = pki().ca;
  return t;
}

tcp_link_options tls_link(std::filesystem::path ca = pki().ca) {
  tcp_link_options o;
  o.connect_timeout = 3s;
  o.timeout = 3s;
  o.tls = tcp_link_tls{.ca_file = std::move(ca)};
  return o;
}

// What the server logged, as records (event, peer, message), thread-safe.
struct log_book {
  std::mutex m;
  std::vector<std::pair<std::string, std::string>> lines;  // event, message
  std::function<void(const dcm_log_record&)> sink() {
    return [this](const dcm_log_record& r) {
      std::lock_guard lock(m);
      lines.emplace_back(r.event, r.message);
    };
  }
  std::size_t count(std::string_view event) {
    std::lock_guard lock(m);
    std::size_t n = 0;
    for (auto& [e, msg] : lines) n += e == event;
    return n;
  }
  std::string first(std::string_view event) {
    std::lock_guard lock(m);
    for (auto& [e, msg] : lines)
      if (e == event) return msg;
    return "(none)";
  }
};

// A raw TCP connection to 127.0.0.1:port (no TLS, no protocol), for garbage.
struct raw_socket {
  int fd = -1;
  explicit raw_socket(std::uint16_t port) {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(fd);
      fd = -1;
    }
  }
  ~raw_socket() {
    if (fd >= 0) ::close(fd);
  }
  void send(const std::string& bytes) const {
    (void)!::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
  }
  // Everything the server sends until it closes, or nullopt when it has not closed within
  // `wait`.
  std::optional<std::string> until_closed(std::chrono::milliseconds wait) const {
    std::string got;
    const auto deadline = std::chrono::steady_clock::now() + wait;
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char buf[4096];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) return got;
      got.append(buf, static_cast<std::size_t>(n));
    }
    return std::nullopt;
  }
};

TEST(Tls, AFleetsMissionsOverTlsWithTokensEqualTheMissionsInProcess) {
  const std::string auth_text =
      "musel-auth: 1\ntokens:\n  - {name: robot-1, role: robot, token: "
      "0123456789abcdef0123456789abcdef}\n";
  dcm_server_options so;
  so.tls = server_tls();
  so.auth = std::make_shared<const dcm_auth>(dcm_auth::parse(auth_text, "auth.yaml"));
  dcm_server server(robot_dcm(), so);
  server.start();
  fleet_options fo;
  fo.port = server.port();
  fo.missions = 8;
  fo.seed = 31;
  fo.robots = 2;
  fo.link = tls_link();
  fo.link.token = "0123456789abcdef0123456789abcdef";
  const fleet_run tls = run_fleet(robot_arena(), fo);
  server.stop();

  dcm local(robot_dcm());
  const arena_runner runner(robot_arena());
  ASSERT_EQ(tls.missions.size(), 8u);
  std::uint64_t events = 0;
  for (std::size_t i = 0; i < 8; ++i) {
    session_link link(local);
    const arena_mission m = runner.run_mission(link, i, 31);
    EXPECT_EQ(m.events, tls.missions[i].events) << "mission " << i;
    EXPECT_EQ(m.outcome, tls.missions[i].outcome);
    EXPECT_FALSE(tls.missions[i].dcm_lost);
    events += m.events.size();
  }
  EXPECT_GT(events, 8u * 3);
  EXPECT_EQ(tls.dcm_errors, 0u);
}

TEST(Tls, AClientWithTheWrongCaIsRefusedWithAClearErrorAndTheServerGoesOn) {
  log_book log;
  dcm_server server(robot_dcm(), {.tls = server_tls(), .log_record = log.sink()});
  server.start();
  const std::string m = message_of<dcm_unavailable>(
      [&] { tcp_link bad("127.0.0.1", server.port(), tls_link(pki().wrong_ca)); });
  EXPECT_NE(m.find("TLS handshake failed: certificate verify failed"), std::string::npos) << m;
  EXPECT_NE(m.find("is " + pki().wrong_ca.string() + " the CA that signed the DCM's certificate?"),
            std::string::npos)
      << m;
  tcp_link good("127.0.0.1", server.port(), tls_link());
  EXPECT_TRUE(good.reset(3).ok);
  EXPECT_EQ(good.report("start_mission").state_name, "searching|full|ok");
  good.close();
  server.stop();
  EXPECT_EQ(log.count("tls_failed"), 1u);
  EXPECT_NE(log.first("tls_failed").find("TLS handshake with 127.0.0.1:"), std::string::npos)
      << log.first("tls_failed");
}

TEST(Tls, TheCertificateMustNameTheHost) {
  dcm_server server(robot_dcm(), {.tls = server_tls()});
  server.start();
  tcp_link_options o = tls_link();
  o.tls->server_name = "dcm.example.org";
  const std::string m =
      message_of<dcm_unavailable>([&] { tcp_link bad("127.0.0.1", server.port(), o); });
  EXPECT_NE(m.find("the DCM's certificate does not name 'dcm.example.org'"), std::string::npos)
      << m;
  o.tls->server_name = "localhost";  // in its subjectAltName
  tcp_link by_name("127.0.0.1", server.port(), o);
  EXPECT_TRUE(by_name.reset(1).ok);
  tcp_link by_name_too("localhost", server.port(), tls_link());
  EXPECT_TRUE(by_name_too.reset(1).ok);
  server.stop();
}

TEST(Tls, APlainClientGetsTlsRequiredAndTheServerGoesOn) {
  log_book log;
  dcm_server server(robot_dcm(),
                    {.tls = server_tls(), .tls_plain_wait = 300ms, .log_record = log.sink()});
  server.start();
  // A robot of before TLS waits for its greeting: it is told in plain text.
  tcp_link_options plain;
  plain.connect_timeout = 3s;
  const std::string m =
      message_of<dcm_unavailable>([&] { tcp_link old("127.0.0.1", server.port(), plain); });
  EXPECT_NE(m.find("refused: this DCM accepts TLS connections only"), std::string::npos) << m;
  // One that speaks first (a person with nc) is told at once.
  raw_socket talker(server.port());
  ASSERT_GE(talker.fd, 0);
  talker.send("{\"type\":\"reset\",\"seed\":1}\n");
  const auto told = talker.until_closed(2s);
  ASSERT_TRUE(told.has_value()) << "not closed";
  const json j = json::parse(*told);
  EXPECT_EQ(j["code"], "tls_required");
  tcp_link good("127.0.0.1", server.port(), tls_link());
  EXPECT_TRUE(good.reset(1).ok);
  server.stop();
  EXPECT_GE(log.count("tls_failed"), 1u);  // rate-limited: the second within a second is counted
}

TEST(Tls, ATlsClientAgainstAPlainServerIsToldTheServerAnsweredInPlainText) {
  dcm_server server(robot_dcm());
  server.start();
  const std::string m =
      message_of<dcm_unavailable>([&] { tcp_link t("127.0.0.1", server.port(), tls_link()); });
  EXPECT_NE(m.find("TLS handshake failed"), std::string::npos) << m;
  EXPECT_NE(m.find("does the DCM serve TLS?"), std::string::npos) << m;
  server.stop();
}

TEST(Tls, GarbageOnATlsPortClosesThatConnectionOnly) {
  log_book log;
  dcm_server server(robot_dcm(), {.idle_timeout = 700ms,
                                  .tls = server_tls(),
                                  .tls_plain_wait = 300ms,
                                  .log_record = log.sink()});
  server.start();
  std::mt19937_64 rng(7);
  auto random_bytes = [&](std::size_t n, bool handshake_first) {
    std::string s(n, '\0');
    for (char& c : s) c = static_cast<char>(rng() & 0xFF);
    if (handshake_first) s[0] = 22;  // looks like a handshake record, then garbage
    return s;
  };
  tcp_link good("127.0.0.1", server.port(), tls_link());  // open through all of it
  std::vector<std::unique_ptr<raw_socket>> all;
  for (int i = 0; i < 12; ++i) {
    auto s = std::make_unique<raw_socket>(server.port());
    ASSERT_GE(s->fd, 0);
    s->send(random_bytes(1 + static_cast<std::size_t>(rng() % 3000), i % 2 == 0));
    all.push_back(std::move(s));
  }
  // A TLS record header that promises more than it sends: the handshake's timeout closes it.
  raw_socket stalled(server.port());
  stalled.send(std::string("\x16\x03\x01\x02\x00\x01", 6));
  for (auto& s : all)
    EXPECT_TRUE(s->until_closed(3s).has_value()) << "a garbage connection stayed open";
  // The stalled one goes at the handshake's timeout (the idle timeout); the good session,
  // pinging meanwhile as a waiting robot does, stays.
  bool stalled_closed = false;
  for (int i = 0; i < 40 && !stalled_closed; ++i) {
    stalled_closed = stalled.until_closed(100ms).has_value();
    EXPECT_TRUE(good.probe());
  }
  EXPECT_TRUE(stalled_closed) << "a stalled handshake was not closed";
  EXPECT_TRUE(good.reset(5).ok);  // the server and the session in it went on
  EXPECT_EQ(good.report("start_mission").state_name, "searching|full|ok");
  tcp_link after("127.0.0.1", server.port(), tls_link());
  EXPECT_TRUE(after.reset(1).ok);
  EXPECT_EQ(server.model().stats().sessions_open, 2u);  // no session for any of the garbage
  good.close();
  after.close();
  server.stop();
  EXPECT_GE(log.count("tls_failed"), 1u);
  EXPECT_EQ(log.count("accept"), 2u);
}

TEST(Tls, ClientCertificatesWhenTheServerAsksForThem) {
  log_book log;
  dcm_server server(robot_dcm(), {.tls = server_tls(true), .log_record = log.sink()});
  server.start();
  // Without a certificate, and with one another CA signed: refused, saying which. (TLS 1.3:
  // the server checks the client's certificate after the client's handshake is done, so the
  // refusal is the alert the greeting's read gets.)
  const std::string none = message_of<dcm_unavailable>([&] {
    tcp_link t("127.0.0.1", server.port(), tls_link());
    t.reset(1);
  });
  EXPECT_NE(none.find("TLS: the DCM refused the connection: tlsv13 alert certificate required (the "
                      "DCM asks for a client certificate: give --tls-cert FILE --tls-key FILE)"),
            std::string::npos)
      << none;
  tcp_link_options wrong = tls_link();
  wrong.tls->cert_file = pki().wrong_client_cert;
  wrong.tls->key_file = pki().wrong_client_key;
  const std::string other = message_of<dcm_unavailable>([&] {
    tcp_link t("127.0.0.1", server.port(), wrong);
    t.reset(1);
  });
  EXPECT_NE(other.find("unknown ca (the DCM does not accept this client certificate: is it "
                       "signed by its --tls-client-ca?)"),
            std::string::npos)
      << other;
  tcp_link_options right = tls_link();
  right.tls->cert_file = pki().client_cert;
  right.tls->key_file = pki().client_key;
  tcp_link robot("127.0.0.1", server.port(), right);
  EXPECT_TRUE(robot.reset(1).ok);
  robot.close();
  server.stop();
  EXPECT_NE(log.first("accept").find("certificate 'robot-7'"), std::string::npos)
      << log.first("accept");
  EXPECT_EQ(log.count("accept"), 1u);
}

TEST(Tls, AFullTlsServerSaysSoThroughTls) {
  dcm_server server(robot_dcm(), {.max_sessions = 1, .tls = server_tls()});
  server.start();
  tcp_link first("127.0.0.1", server.port(), tls_link());
  const std::string m =
      message_of<dcm_unavailable>([&] { tcp_link second("127.0.0.1", server.port(), tls_link()); });
  EXPECT_NE(m.find("refused: the server has 1 sessions, its limit"), std::string::npos) << m;
  server.stop();
}

TEST(Tls, StoppingWhileAHandshakeWaitsIsPrompt) {
  dcm_server server(robot_dcm(), {.idle_timeout = 0ms, .tls = server_tls()});
  server.start();
  raw_socket stalled(server.port());
  stalled.send(std::string("\x16\x03\x01\x02\x00", 5));
  std::this_thread::sleep_for(100ms);
  const auto t0 = std::chrono::steady_clock::now();
  server.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);  // not the shutdown grace (1 s)
  EXPECT_TRUE(stalled.until_closed(1s).has_value());
}

TEST(Tls, CheckNamesTheFileAndTheProblem) {
  auto check_message = [](dcm_tls_options t) {
    dcm_server_options o;
    o.tls = std::move(t);
    return message_of<std::runtime_error>([&] { dcm_server::check(o); });
  };
  EXPECT_EQ(check_message(server_tls()), "(no error)");
  EXPECT_EQ(check_message(server_tls(true)), "(no error)");
  const std::filesystem::path dir = scratch_dir();
  dcm_tls_options t = server_tls();
  t.key_file = pki().other_key;
  EXPECT_EQ(check_message(t), "--tls-key " + pki().other_key.string() +
                                  ": does not match the certificate of --tls-cert " +
                                  pki().server_cert.string());
  t = server_tls();
  t.cert_file = dir / "missing.pem";
  EXPECT_EQ(check_message(t), "--tls-cert " + (dir / "missing.pem").string() + ": no such file");
  { std::ofstream(dir / "junk.pem") << "not a certificate\n"; }
  t = server_tls();
  t.cert_file = dir / "junk.pem";
  EXPECT_NE(check_message(t).find("--tls-cert " + (dir / "junk.pem").string() +
                                  ": not a PEM certificate"),
            std::string::npos);
  t = server_tls();
  t.key_file = pki().server_cert;  // a certificate where the key should be
  EXPECT_NE(check_message(t).find("--tls-key " + pki().server_cert.string() +
                                  ": not an unencrypted PEM private key"),
            std::string::npos)
      << check_message(t);
  t = server_tls(true);
  t.client_ca_file = dir / "junk.pem";
  EXPECT_NE(check_message(t).find("--tls-client-ca " + (dir / "junk.pem").string() +
                                  ": no PEM certificate in it"),
            std::string::npos);
  t = server_tls();
  t.key_file.clear();
  EXPECT_EQ(check_message(t), "--tls-cert needs --tls-key FILE");
  // And the client's files, before it connects.
  tcp_link_options o = tls_link(dir / "missing-ca.pem");
  EXPECT_EQ(message_of<std::runtime_error>([&] { tcp_link t("127.0.0.1", 1, o); }),
            "--tls-ca " + (dir / "missing-ca.pem").string() + ": no such file");
}

// A command's exit code and its stdout and stderr together.
std::pair<int, std::string> run_command(const std::string& cmd) {
  std::FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  std::string out;
  char buf[512];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = ::pclose(p);
  return {WEXITSTATUS(status), out};
}

// The two processes of a robot lab: musel serve with TLS, musel robot with --tls-ca.
TEST(Tls, MuselRobotRunsItsMissionsAgainstMuselServeOverTls) {
  if (!std::filesystem::exists(musel_binary())) GTEST_SKIP() << "no musel binary";
  const served s = spawn_serve(
      musel_binary(), {"--model", robot_file("plant.yaml"), "--costs", robot_file("costs.csv"),
                       "--sessions", "1", "--quiet", "--tls-cert", pki().server_cert.string(),
                       "--tls-key", pki().server_key.string()});
  ASSERT_GT(s.pid, 0);
  const std::string prefix = "musel serve: listening on 127.0.0.1:";
  if (s.first_line.rfind(prefix, 0) != 0) {
    await_exit(s.pid, 0);
    FAIL() << s.first_line;
  }
  const std::string port = std::to_string(std::stoi(s.first_line.substr(prefix.size())));
  EXPECT_NE(s.first_line.find(" with TLS (model robot"), std::string::npos) << s.first_line;
  const std::string robot = musel_binary().string() + " robot --scenario " +
                            robot_file("arena.yaml") + " --connect 127.0.0.1:" + port +
                            " --missions 3 --quiet";
  // The wrong CA first: refused (exit 3) without a session, so --sessions 1 still waits.
  const auto [refused, why] = run_command(robot + " --tls-ca " + pki().wrong_ca.string());
  EXPECT_EQ(refused, 3) << why;
  EXPECT_NE(why.find("TLS handshake failed: certificate verify failed"), std::string::npos) << why;
  const auto [code, out] = run_command(robot + " --tls-ca " + pki().ca.string() + " --json");
  EXPECT_EQ(code, 0) << out;
  const json j = json::parse(out, nullptr, false);
  ASSERT_TRUE(j.is_object()) << out;
  EXPECT_EQ(j["missions"].size(), 3u);
  EXPECT_EQ(j["returned"].get<int>() + j["destroyed"].get<int>() + j["stranded"].get<int>() +
                j["timeout"].get<int>(),
            3);
  EXPECT_EQ(j["dcm_lost"], 0);
  EXPECT_EQ(j["dcm_errors"], 0);
  const auto status = await_exit(s.pid, 10);
  ASSERT_TRUE(status && WIFEXITED(*status)) << "musel serve did not exit after its session";
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  // Usage errors of the client's options.
  const auto [usage, message] = run_command(robot + " --tls-cert " + pki().client_cert.string());
  EXPECT_EQ(usage, 2);
  EXPECT_NE(message.find("--tls-cert, --tls-key and --tls-server-name need --tls-ca FILE"),
            std::string::npos)
      << message;
}

// `musel serve --check` with the TLS files: exit 0 with "TLS" in its line, or exit 1 with
// the located error.
TEST(Tls, ServeCheckValidatesTheTlsFiles) {
  if (!std::filesystem::exists(musel_binary())) GTEST_SKIP() << "no musel binary";
  auto run = [](const std::string& args) {
    return run_command(musel_binary().string() + " serve --check --model " +
                       robot_file("plant.yaml") + " --costs " + robot_file("costs.csv") + " " +
                       args);
  };
  const std::string cert = pki().server_cert.string(), key = pki().server_key.string();
  auto [ok, line] = run("--tls-cert " + cert + " --tls-key " + key);
  EXPECT_EQ(ok, 0) << line;
  EXPECT_NE(line.find(", TLS); it would listen on 127.0.0.1:0"), std::string::npos) << line;
  auto [bad, message] = run("--tls-cert " + cert + " --tls-key " + pki().other_key.string());
  EXPECT_EQ(bad, 1);
  EXPECT_EQ(message, "musel: --tls-key " + pki().other_key.string() +
                         ": does not match the certificate of --tls-cert " + cert + "\n");
  auto [usage, half] = run("--tls-cert " + cert);
  EXPECT_EQ(usage, 2);
  EXPECT_EQ(half, "musel: --tls-cert needs --tls-key FILE\n");
  // Beyond loopback with tokens, TLS is recommended: a warning without it, none with it.
  const auto auth = scratch_dir() / "auth.yaml";
  {
    std::ofstream(auth) << "musel-auth: 1\ntokens:\n  - {name: robot-1, role: robot, token: "
                           "0123456789abcdef0123456789abcdef}\n";
  }
  std::filesystem::permissions(
      auth, std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
  auto [lab, warned] = run("--host 0.0.0.0 --auth " + auth.string());
  EXPECT_EQ(lab, 0) << warned;
  EXPECT_NE(warned.find("musel: warning: listening on 0.0.0.0 without TLS: the tokens and every "
                        "event cross the network in clear text; give --tls-cert FILE --tls-key "
                        "FILE"),
            std::string::npos)
      << warned;
  auto [secure, quiet] =
      run("--host 0.0.0.0 --auth " + auth.string() + " --tls-cert " + cert + " --tls-key " + key);
  EXPECT_EQ(secure, 0) << quiet;
  EXPECT_EQ(quiet.find("warning"), std::string::npos) << quiet;
}

}  // namespace
}  // namespace musel
