// No single client can stall or lock out the fleet (docs/protocol.md, "Transport"): silent
// sessions time out (a quiet robot's link pings), one address cannot take every session, and
// refusals are logged at most once a second with a count.
#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "support/models.hpp"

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

TEST(DcmLimits, ASilentSessionIsToldAndClosedAndAPingingOneStays) {
  dcm_server srv(robot_dcm(), {.idle_timeout = 400ms});
  srv.start();
  tcp_link silent("127.0.0.1", srv.port());
  EXPECT_EQ(json::parse(silent.greeting())["idle_timeout"], 0.4);
  tcp_link quiet("127.0.0.1", srv.port());
  const auto until = std::chrono::steady_clock::now() + 1s;
  while (std::chrono::steady_clock::now() < until) {
    EXPECT_TRUE(quiet.probe());  // pings once a third of the timeout has passed
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_TRUE(quiet.reset(1).ok);                     // still there after 2.5 timeouts
  const json told = json::parse(silent.read_line());  // the error the server sent, unasked
  EXPECT_EQ(told["code"], "timeout");
  EXPECT_EQ(told["message"],
            "no request for 0.4 s: the session is closed (send a ping to keep an idle session)");
  EXPECT_THROW(silent.reset(1), dcm_unavailable);
  srv.stop();
}

TEST(DcmLimits, OneAddressCannotTakeEverySessionAndRefusalsAreLoggedOnceASecond) {
  std::mutex m;
  std::vector<std::string> log;
  dcm_server srv(robot_dcm(), {.max_sessions_per_peer = 2, .log = [&](std::string_view l) {
                                 std::lock_guard lock(m);
                                 if (l.find("refused") != std::string_view::npos)
                                   log.emplace_back(l);
                               }});
  srv.start();
  tcp_link a("127.0.0.1", srv.port()), b("127.0.0.1", srv.port());
  for (int i = 0; i < 20; ++i) {
    const std::string m = message_of<dcm_unavailable>([&] { tcp_link c("127.0.0.1", srv.port()); });
    EXPECT_NE(m.find("127.0.0.1 has 2 sessions open here, the limit per address"),
              std::string::npos)
        << m;
  }
  a.close();
  const auto deadline = std::chrono::steady_clock::now() + 2s;
  bool reopened = false;
  while (!reopened && std::chrono::steady_clock::now() < deadline) {
    try {
      tcp_link c("127.0.0.1", srv.port());
      reopened = true;
    } catch (const dcm_unavailable&) {
      std::this_thread::sleep_for(10ms);
    }
  }
  EXPECT_TRUE(reopened) << "a closed session's place was not given back";
  srv.stop();
  std::lock_guard lock(m);
  EXPECT_LE(log.size(), 3u);  // 20 refusals in well under a second or two
  ASSERT_FALSE(log.empty());
}

TEST(DcmLimits, APingIsAnsweredForAnyRole) {
  dcm d(robot_dcm());
  dcm_connection c(d);
  EXPECT_EQ(json::parse(c.handle(R"({"type":"ping","id":7})")),
            json::parse(R"({"type":"pong","ok":true,"id":7})"));
}

TEST(DcmLimits, StoppingTellsEverySessionAndEndsWithinTheGrace) {
  dcm_server srv(robot_dcm(), {.shutdown_grace = 500ms});
  srv.start();
  tcp_link a("127.0.0.1", srv.port()), b("127.0.0.1", srv.port());
  EXPECT_TRUE(a.reset(1).ok);
  const auto t0 = std::chrono::steady_clock::now();
  srv.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);  // both said goodbye at once
  for (tcp_link* l : {&a, &b}) {
    const json told = json::parse(l->read_line());
    EXPECT_EQ(told["code"], "shutting_down");
    EXPECT_THROW(l->reset(2), dcm_unavailable);
  }
}

}  // namespace
