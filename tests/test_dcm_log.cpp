// The server's log as records with fields (dcm_server_options::log_record, musel serve
// --log-format json), and what a hello for a protocol version gets (docs/protocol.md,
// "Versions").
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>
#include <variant>
#include <vector>

#include "musel/dcm/auth.hpp"
#include "musel/dcm/client.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/dcm/server.hpp"
#include "support/models.hpp"
#include "support/process.hpp"

namespace {

using namespace musel;
using namespace musel::fixtures;
using namespace std::chrono_literals;
using json = nlohmann::json;

dcm_server_config robot_dcm() {
  dcm_server_config c;
  c.plant = costed_robot_plant();
  return c;
}

const std::string tokens =
    "musel-auth: 1\ntokens:\n"
    "  - {name: robot-1, role: robot, token: 0123456789abcdef0123456789abcdef}\n"
    "  - {name: alice, role: operator, token: fedcba9876543210fedcba9876543210}\n";

// A record as JSON, as the CLI writes it, without the time.
json as_json(const dcm_log_record& r) {
  json j{{"level", r.level},
         {"event", r.event},
         {"session", r.session},
         {"peer", r.peer},
         {"message", r.message}};
  for (const dcm_log_field& f : r.fields)
    std::visit([&](const auto& v) { j[f.name] = v; }, f.value);
  return j;
}

TEST(DcmLog, RecordsCarryTheEventTheSessionThePeerAndTheirFields) {
  std::mutex m;
  std::vector<json> log;
  std::vector<std::string> text;
  dcm_server_options o;
  o.auth = std::make_shared<const dcm_auth>(dcm_auth::parse(tokens, "auth.yaml"));
  o.max_sessions = 3;
  o.idle_timeout = 600ms;
  o.unauthorized_delay = 50ms;
  o.log = [&](std::string_view l) {
    std::lock_guard lock(m);
    text.emplace_back(l);
  };
  o.log_record = [&](const dcm_log_record& r) {
    std::lock_guard lock(m);
    log.push_back(as_json(r));
  };
  dcm_server srv(robot_dcm(), o);
  srv.start();
  tcp_link_options robot_o, operator_o;
  robot_o.token = "0123456789abcdef0123456789abcdef";
  operator_o.token = "fedcba9876543210fedcba9876543210";
  {
    tcp_link robot("127.0.0.1", srv.port(), robot_o);
    tcp_link op("127.0.0.1", srv.port(), operator_o);
    EXPECT_TRUE(robot.reset(1).ok);
    EXPECT_TRUE(robot.report("start_mission").ok);
    op.load_inline(R"({"enabled":{}})", "empty");
    EXPECT_THROW(op.load_inline("not a supervisor", "bad"), model_error);
    tcp_link_options wrong;
    wrong.token = "not-a-token-of-this-server";
    EXPECT_THROW(tcp_link("127.0.0.1", srv.port(), wrong), dcm_unavailable);
    robot.close();
    op.close();
  }
  {
    tcp_link silent("127.0.0.1", srv.port(), robot_o);  // times out
    std::this_thread::sleep_for(900ms);
  }
  {
    tcp_link a("127.0.0.1", srv.port(), robot_o), b("127.0.0.1", srv.port(), robot_o),
        c("127.0.0.1", srv.port(), robot_o);
    EXPECT_THROW(tcp_link("127.0.0.1", srv.port(), robot_o), dcm_unavailable);  // server_full
    srv.stop();
  }
  std::lock_guard lock(m);
  ASSERT_EQ(text.size(), log.size());  // the same events to both callbacks
  std::map<std::string, std::vector<json>> by_event;
  for (std::size_t i = 0; i < log.size(); ++i) {
    EXPECT_EQ(log[i]["message"], text[i]);
    by_event[log[i]["event"].get<std::string>()].push_back(log[i]);
  }
  for (const char* e : {"accept", "hello", "unauthorized", "load", "load_failed", "timeout",
                        "close", "refuse", "shutdown"})
    EXPECT_FALSE(by_event[e].empty()) << "no " << e << " record";
  const json& accept = by_event["accept"].front();
  EXPECT_EQ(accept["level"], "info");
  EXPECT_EQ(accept["session"], 1);
  EXPECT_EQ(accept["peer"].get<std::string>().rfind("127.0.0.1:", 0), 0u) << accept;
  EXPECT_EQ(accept["tls"], false);
  const json& hello = by_event["hello"].front();
  EXPECT_EQ(hello["name"], "robot-1");
  EXPECT_EQ(hello["role"], "robot");
  EXPECT_EQ(hello["session"], 1);
  EXPECT_EQ(by_event["unauthorized"].front()["level"], "warning");
  EXPECT_EQ(by_event["load"].front()["generation"], 2);
  EXPECT_EQ(by_event["load_failed"].front()["code"], "load_failed");
  EXPECT_EQ(by_event["timeout"].front()["idle_seconds"], 0.6);
  const json& close = by_event["close"].front();
  EXPECT_EQ(close["session"], 1);
  EXPECT_EQ(close["events"], 1);
  EXPECT_EQ(close["errors"], 0);
  const json& refuse = by_event["refuse"].front();
  EXPECT_EQ(refuse["code"], "server_full");
  EXPECT_EQ(refuse["session"], 0);  // none: refused before a session
  EXPECT_EQ(refuse["reason"], "the server has 3 sessions, its limit");
  EXPECT_EQ(by_event["shutdown"].front()["open"], 3);
}

TEST(DcmLog, MuselServeLogFormatJsonWritesOneObjectWithFieldsPerLine) {
  const auto musel = musel_binary();
  if (!std::filesystem::exists(musel)) GTEST_SKIP() << "no musel binary at " << musel;
  const auto dir = scratch_dir();
  const served s =
      spawn_serve(musel,
                  {"--model", robot_file("plant.yaml"), "--costs", robot_file("costs.csv"),
                   "--sessions", "1", "--log-format", "json", "--json"},
                  dir / "stderr");
  ASSERT_GT(s.pid, 0);
  const json first = json::parse(s.first_line, nullptr, false);
  ASSERT_TRUE(first.is_object()) << s.first_line;
  {
    tcp_link robot("127.0.0.1", first["port"].get<std::uint16_t>());
    EXPECT_TRUE(robot.reset(1).ok);
    EXPECT_TRUE(robot.report("start_mission").ok);
    robot.close();
  }
  const auto status = await_exit(s.pid, 10);
  ASSERT_TRUE(status && WIFEXITED(*status)) << "musel serve did not exit after its session";
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  std::istringstream in(read_file(dir / "stderr"));
  std::map<std::string, json> by_event;
  std::string line;
  std::size_t lines = 0;
  while (std::getline(in, line)) {
    const json j = json::parse(line, nullptr, false);
    ASSERT_TRUE(j.is_object()) << "not a JSON object: " << line;
    for (const char* key : {"ts", "level", "source", "event", "session", "peer", "message"})
      EXPECT_TRUE(j.contains(key)) << key << " missing in " << line;
    EXPECT_EQ(j["ts"].get<std::string>().size(), std::string("2026-12-17T09:58:50.831Z").size());
    by_event.emplace(j["event"].get<std::string>(), j);  // the first of each
    ++lines;
  }
  EXPECT_GE(lines, 3u);
  ASSERT_TRUE(by_event.count("accept"));
  EXPECT_EQ(by_event["accept"]["session"], 1);
  EXPECT_EQ(by_event["accept"]["peer"].get<std::string>().rfind("127.0.0.1:", 0), 0u);
  ASSERT_TRUE(by_event.count("close"));
  EXPECT_EQ(by_event["close"]["events"], 1);
  EXPECT_EQ(by_event["close"]["decisions"].is_number(), true);
  ASSERT_TRUE(by_event.count("shutdown"));
  EXPECT_EQ(by_event["shutdown"]["reason"], "sessions");
}

TEST(DcmProtocolVersion, AVersion1HelloGetsTheGreetingAndAnotherVersionAClearError) {
  dcm d(robot_dcm());
  dcm_connection c(d);
  const json one = json::parse(c.handle(R"({"type":"hello","protocol":1,"id":1})"));
  EXPECT_EQ(one["type"], "hello");
  EXPECT_EQ(one["protocol"], 1);
  EXPECT_EQ(one["ok"], true);
  const json none = json::parse(c.handle(R"({"type":"hello"})"));  // no version: ours
  EXPECT_EQ(none["type"], "hello");
  const json two = json::parse(c.handle(R"({"type":"hello","protocol":2})"));
  EXPECT_EQ(two["code"], "bad_field");
  EXPECT_EQ(two["message"],
            "this DCM speaks protocol 1; the client asks for 2: use a client of protocol 1");
  EXPECT_FALSE(c.closing());  // without --auth the session goes on
  const json text = json::parse(c.handle(R"({"type":"hello","protocol":"1"})"));
  EXPECT_EQ(text["message"],
            "this DCM speaks protocol 1; the client asks for \"1\": use a client of protocol 1");
}

TEST(DcmProtocolVersion, WithTokensAHelloForAnotherVersionIsRefusedWithTheVersions) {
  dcm d(robot_dcm());
  const dcm_auth a = dcm_auth::parse(tokens, "auth.yaml");
  dcm_connection c(d, true, dcm_max_line, &a);
  const json two = json::parse(
      c.handle(R"({"type":"hello","protocol":2,"token":"0123456789abcdef0123456789abcdef"})"));
  EXPECT_EQ(two["code"], "unauthorized");
  EXPECT_EQ(two["message"],
            "this DCM speaks protocol 1; the client asks for 2: use a client of protocol 1");
  EXPECT_FALSE(two.contains("state"));  // nothing about the model
  EXPECT_TRUE(c.refused());
  dcm_connection ok(d, true, dcm_max_line, &a);
  const json one = json::parse(
      ok.handle(R"({"type":"hello","protocol":1,"token":"0123456789abcdef0123456789abcdef"})"));
  EXPECT_EQ(one["role"], "robot");
}

TEST(DcmProtocolVersion, TheClientRefusesAGreetingOfAnotherVersion) {
  // A fake DCM of protocol 2 on an ephemeral port: one greeting, then silence.
  const int listener = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(listener, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(listener, 1), 0);
  socklen_t len = sizeof a;
  ::getsockname(listener, reinterpret_cast<sockaddr*>(&a), &len);
  std::thread fake([listener] {
    const int c = ::accept(listener, nullptr, nullptr);
    const std::string hello = R"({"type":"hello","protocol":2,"auth":"none","session":1})"
                              "\n";
    (void)!::send(c, hello.data(), hello.size(), MSG_NOSIGNAL);
    char buf[64];
    (void)!::recv(c, buf, sizeof buf, 0);  // until the client closes
    ::close(c);
  });
  const std::string m =
      message_of<dcm_unavailable>([&] { tcp_link t("127.0.0.1", ntohs(a.sin_port)); });
  fake.join();
  ::close(listener);
  EXPECT_NE(m.find("the DCM speaks protocol 2; this client speaks protocol 1"), std::string::npos)
      << m;
}

}  // namespace
