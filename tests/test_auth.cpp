// Who may talk to the DCM (dcm/auth.hpp, docs/deployment.md): the auth file's located errors,
// the token check, the hello that must come first, the roles, and the server that will not
// listen beyond loopback without tokens.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>

#include "musel/dcm/auth.hpp"
#include "musel/dcm/client.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/dcm/server.hpp"
#include "musel/error.hpp"
#include "support/models.hpp"

namespace {

using namespace musel;
using namespace musel::fixtures;
using json = nlohmann::json;

const std::string robot_token = "robot-token-0123456789";
const std::string operator_token = "operator-token-abcdefghij";

const std::string tokens =
    "musel-auth: 1\n"
    "tokens:\n"
    "  - {name: robot-1, role: robot, token: " +
    robot_token +
    "}\n"
    "  - {name: alice, role: operator, token: " +
    operator_token + "}\n";

std::string parse_message(const std::string& text) {
  try {
    dcm_auth::parse(text, "auth.yaml");
  } catch (const parse_error& e) {
    return e.diagnostics().front().str();
  }
  return "(no error)";
}

TEST(AuthFile, TokensAreCheckedWholeAndNamed) {
  const dcm_auth a = dcm_auth::parse(tokens, "auth.yaml");
  EXPECT_EQ(a.size(), 2u);
  const auto r = a.check(robot_token);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->name, "robot-1");
  EXPECT_EQ(r->role, dcm_role::robot);
  EXPECT_EQ(a.check(operator_token)->role, dcm_role::operator_);
  EXPECT_FALSE(a.check(robot_token.substr(0, 10)));  // a prefix
  EXPECT_FALSE(a.check(robot_token + "x"));          // longer
  EXPECT_FALSE(a.check(""));
}

TEST(AuthFile, MistakesAreLocatedAndNeverQuoteAToken) {
  EXPECT_EQ(parse_message("musel-auth: 1\ntokens:\n  - {name: r, role: robot, token: short}\n"),
            "auth.yaml:3:35: a token needs at least 16 characters (this one has 5); make one "
            "with: openssl rand -hex 24");
  EXPECT_EQ(parse_message("musel-auth: 1\ntokens:\n  - {name: r, role: robots, token: "
                          "0123456789abcdef}\n"),
            "auth.yaml:3:21: unknown role 'robots' (did you mean 'robot'?) (robot or operator)");
  EXPECT_EQ(parse_message("musel-auth: 1\ntokens:\n  - {name: r, role: robot, token: "
                          "0123456789abcdef}\n  - {name: r, role: robot, token: "
                          "0123456789abcdefg}\n"),
            "auth.yaml:4:5: the name 'r' is given twice");
  EXPECT_EQ(parse_message("musel-auth: 1\ntokens:\n  - {name: r, role: robot, token: "
                          "0123456789abcdef}\n  - {name: s, role: robot, token: "
                          "0123456789abcdef}\n"),
            "auth.yaml:4:5: token 's' has the same token as an earlier one");
  EXPECT_EQ(parse_message("musel-auth: 1\n"),
            "auth.yaml: the auth file has no tokens: nobody could connect");
}

TEST(AuthFile, AFileOthersMayReadIsWarnedAbout) {
  const auto dir = scratch_dir();
  const auto file = dir / "auth.yaml";
  std::ofstream(file) << tokens;
  ::chmod(file.c_str(), 0644);
  std::vector<std::string> warnings;
  dcm_auth::read(file, &warnings);
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_NE(warnings[0].find("may be read by others (mode 644)"), std::string::npos) << warnings[0];
  ::chmod(file.c_str(), 0600);
  warnings.clear();
  dcm_auth::read(file, &warnings);
  EXPECT_TRUE(warnings.empty());
}

dcm_server_config robot_dcm() {
  dcm_server_config c;
  c.plant = costed_robot_plant();
  return c;
}

TEST(AuthProtocol, NothingButAHelloWithATokenBeforeTheToken) {
  const dcm_auth a = dcm_auth::parse(tokens, "auth.yaml");
  dcm d(robot_dcm());
  {
    dcm_connection c(d, true, dcm_max_line, &a);
    const json hello = json::parse(c.greeting());
    EXPECT_EQ(hello["auth"], "required");
    EXPECT_FALSE(hello.contains("events"));  // nothing about the model yet
    EXPECT_FALSE(hello.contains("state_name"));
    const json r = json::parse(c.handle(R"({"type":"reset","seed":1})"));
    EXPECT_EQ(r["code"], "unauthorized");
    EXPECT_FALSE(r.contains("state_name"));
    EXPECT_TRUE(c.closing());
    EXPECT_TRUE(c.refused());
  }
  for (const char* junk : {"", "not json", "[1]", R"({"type":"hello","token":7})"}) {
    // Found by fuzz_auth: a malformed first line answered with the session's state.
    dcm_connection c(d, true, dcm_max_line, &a);
    const json r = json::parse(c.handle(junk));
    EXPECT_EQ(r["code"], "unauthorized") << junk;
    EXPECT_FALSE(r.contains("state_name")) << junk;
    EXPECT_TRUE(c.refused()) << junk;
  }
  {
    dcm_connection c(d, true, dcm_max_line, &a);
    EXPECT_FALSE(json::parse(c.line_too_long(10)).contains("state_name"));
    EXPECT_TRUE(c.refused());
  }
  {
    dcm_connection c(d, true, dcm_max_line, &a);
    const json r = json::parse(c.handle(R"({"type":"hello","token":"operator-token-abcdefghiJ"})"));
    EXPECT_EQ(r["code"], "unauthorized");
    EXPECT_EQ(r["message"], "the token is not valid here");  // and not the token
    EXPECT_TRUE(c.refused());
  }
}

TEST(AuthProtocol, ARobotCannotSwitchTheFleetsSupervisor) {
  // The trial's first finding: anyone connected could load the open plant for every robot.
  const dcm_auth a = dcm_auth::parse(tokens, "auth.yaml");
  dcm d(robot_dcm());
  dcm_connection robot(d, true, dcm_max_line, &a);
  const json hello =
      json::parse(robot.handle(json{{"type", "hello"}, {"token", robot_token}}.dump()));
  EXPECT_EQ(hello["type"], "hello");
  EXPECT_EQ(hello["role"], "robot");
  EXPECT_EQ(hello["name"], "robot-1");
  EXPECT_TRUE(hello.contains("events"));
  const json load = json::parse(
      robot.handle(json{{"type", "load"}, {"inline", read_file(robot_file("plant.yaml"))}}.dump()));
  EXPECT_EQ(load["code"], "forbidden");
  EXPECT_EQ(load["message"], "load needs the operator role; this session is robot 'robot-1'");
  EXPECT_EQ(d.generation(), 1u);
  EXPECT_FALSE(robot.closing());  // a refused request, not a refused session
  EXPECT_TRUE(json::parse(robot.handle(R"({"type":"reset","seed":3})"))["ok"].get<bool>());
  const json stats = json::parse(robot.handle(R"({"type":"stats"})"));
  EXPECT_TRUE(stats["server"].is_null());  // its own session only
  EXPECT_EQ(stats["session"]["resets"], 1);

  dcm_connection op(d, true, dcm_max_line, &a);
  op.handle(json{{"type", "hello"}, {"token", operator_token}}.dump());
  const json loaded = json::parse(
      op.handle(json{{"type", "load"}, {"inline", read_file(robot_file("spec-s1.yaml"))}}.dump()));
  EXPECT_EQ(loaded["type"], "loaded") << loaded.dump();
  EXPECT_EQ(d.generation(), 2u);
}

TEST(AuthServer, NoListeningBeyondLoopbackWithoutTokens) {
  dcm_server open(robot_dcm(), {.host = "0.0.0.0"});
  try {
    open.start();
    FAIL() << "it listened on 0.0.0.0 without --auth";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind("refusing to listen on 0.0.0.0:0 without --auth", 0), 0u)
        << e.what();
  }
  auto a = std::make_shared<const dcm_auth>(dcm_auth::parse(tokens, "auth.yaml"));
  dcm_server guarded(robot_dcm(), {.host = "0.0.0.0", .auth = a});
  EXPECT_NO_THROW(guarded.start());
  guarded.stop();
}

TEST(AuthServer, ARobotWithItsTokenRunsAndAWrongTokenWaitsAndIsClosed) {
  auto a = std::make_shared<const dcm_auth>(dcm_auth::parse(tokens, "auth.yaml"));
  std::vector<std::string> log;
  std::mutex log_mutex;
  dcm_server srv(robot_dcm(), {.auth = a,
                               .unauthorized_delay = std::chrono::milliseconds(300),
                               .log = [&](std::string_view l) {
                                 std::lock_guard lock(log_mutex);
                                 log.emplace_back(l);
                               }});
  srv.start();
  tcp_link_options with;
  with.token = robot_token;
  tcp_link robot("127.0.0.1", srv.port(), with);
  EXPECT_TRUE(robot.reset(1).ok);
  EXPECT_EQ(robot.report("start_mission").state_name, "searching|full|ok");
  robot.close();

  EXPECT_NE(message_of<dcm_unavailable>([&] {
              tcp_link none("127.0.0.1", srv.port());
            }).find("the DCM needs a token"),
            std::string::npos);
  tcp_link_options wrong;
  wrong.token = "not-a-token-of-this-server";
  EXPECT_NE(message_of<dcm_unavailable>([&] {
              tcp_link bad("127.0.0.1", srv.port(), wrong);
            }).find("the DCM refused the token: the token is not valid here"),
            std::string::npos);
  {
    // A raw client sees the close only after the delay: guessing costs time.
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(srv.port());
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    const std::string line = R"({"type":"hello","token":"guess-guess-guess-guess"})"
                             "\n";
    ASSERT_EQ(::write(fd, line.data(), line.size()), static_cast<ssize_t>(line.size()));
    const auto t0 = std::chrono::steady_clock::now();
    std::string got;
    char buf[4096];
    for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;)
      got.append(buf, static_cast<std::size_t>(n));
    const auto waited = std::chrono::steady_clock::now() - t0;
    ::close(fd);
    EXPECT_NE(got.find("\"code\":\"unauthorized\""), std::string::npos) << got;
    EXPECT_GE(waited, std::chrono::milliseconds(250));
  }
  srv.stop();
  std::lock_guard lock(log_mutex);
  bool named = false, refused = false;
  for (const std::string& l : log) {
    named = named || l.find("is robot 'robot-1'") != std::string::npos;
    refused = refused || l.find("refused (127.0.0.1") != std::string::npos;
    EXPECT_EQ(l.find(robot_token), std::string::npos) << l;
    EXPECT_EQ(l.find("not-a-token-of-this-server"), std::string::npos) << l;
  }
  EXPECT_TRUE(named);
  EXPECT_TRUE(refused);
}

}  // namespace
