// The live view's arena (musel paper --live): robots send their pose with their events (the
// protocol's optional `pose` field), the DCM keeps the latest per session, and /api/arena
// serves them beside the arena's geometry. Malformed poses are refused with the protocol's
// located error; clients without poses are unaffected.
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/http_view.hpp"
#include "musel/dcm/server.hpp"
#include "musel/robot/testbed/testbed.hpp"
#include "support/models.hpp"
#include "support/robot.hpp"

namespace musel {
namespace {

using namespace fixtures;
using nlohmann::json;

json get_json(std::uint16_t port, const std::string& path, int& status) {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(5, 0);
  httplib::Result r = c.Get(path.c_str());
  if (!r) {
    status = -1;
    return json();
  }
  status = r->status;
  return json::parse(r->body, nullptr, false);
}

// The arena's robots by session number.
std::map<std::uint64_t, json> robots_by_session(const json& arena) {
  std::map<std::uint64_t, json> out;
  for (const json& r : arena.at("robots")) out[r.at("session").get<std::uint64_t>()] = r;
  return out;
}

TEST(LiveArena, PosesSentWithEventsAreServedByTheArena) {
  dcm_server server(dcm_server_config{
      .plant = costed_robot_plant(), .decide = decide_mode::sample, .live = true});
  server.start();
  http_view view(server.model(),
                 {.arena = R"({"width": 100, "height": 50, "units": [], "enemy": null})"});
  view.start();

  tcp_link a("127.0.0.1", server.port());
  tcp_link b("127.0.0.1", server.port());
  tcp_link old("127.0.0.1", server.port());  // never sends a pose
  a.reset(1);
  a.pose({10.25, 20.5, 0.75});
  EXPECT_TRUE(a.report("start_mission").ok);
  b.reset(2);
  const json rb = json::parse(b.request(
      R"({"type":"event","event":"start_mission","pose":{"x":-3.5,"y":7,"angle":-1.5}})"));
  EXPECT_EQ(rb["ok"], true) << rb.dump();
  old.reset(3);
  const dcm_reply ro = old.report("start_mission");
  EXPECT_TRUE(ro.ok) << ro.message;

  int status = 0;
  json arena = get_json(view.port(), "/api/arena", status);
  ASSERT_EQ(status, 200) << arena.dump();
  EXPECT_EQ(arena["width"], 100);
  EXPECT_EQ(arena["height"], 50);
  EXPECT_TRUE(arena.contains("time"));
  auto robots = robots_by_session(arena);
  ASSERT_EQ(robots.size(), 2u) << arena.dump();  // the old client has no pose
  const json& ra = robots.at(a.session());
  EXPECT_EQ(ra["x"], 10.25);
  EXPECT_EQ(ra["y"], 20.5);
  EXPECT_EQ(ra["angle"], 0.75);
  EXPECT_EQ(ra["state"], ro.state_name);  // both robots took start_mission from the start
  const json& rbj = robots.at(b.session());
  EXPECT_EQ(rbj["x"], -3.5);
  EXPECT_EQ(rbj["y"], 7);
  EXPECT_EQ(rbj["angle"], -1.5);
  EXPECT_EQ(robots.count(old.session()), 0u);
  // The fleet still lists all three.
  const json fleet = get_json(view.port(), "/api/fleet", status);
  EXPECT_EQ(fleet["sessions"].size(), 3u);

  // A pose goes once: the next event without one leaves the latest in place; a decide
  // carries the next.
  EXPECT_TRUE(a.decide().ok);
  arena = get_json(view.port(), "/api/arena", status);
  robots = robots_by_session(arena);
  EXPECT_EQ(robots.at(a.session())["x"], 10.25);
  a.pose({1, 2, 3});
  EXPECT_TRUE(a.decide().ok);
  arena = get_json(view.port(), "/api/arena", status);
  robots = robots_by_session(arena);
  EXPECT_EQ(robots.at(a.session())["x"], 1);
  EXPECT_EQ(robots.at(a.session())["y"], 2);
  EXPECT_EQ(robots.at(a.session())["angle"], 3);

  // Malformed poses: refused with the field named, the session's state and pose unchanged.
  struct bad {
    const char* pose;
    const char* code;
    const char* names;
  };
  const bad cases[] = {{R"([1, 2, 3])", "bad_field", "'pose' must be an object"},
                       {R"({"x": 1, "angle": 0})", "missing_field", "missing 'pose.y'"},
                       {R"({"x": "1", "y": 0, "angle": 0})", "bad_field", "'pose.x' must be"},
                       {R"({"x": 1, "y": 0, "angle": true})", "bad_field", "'pose.angle' must be"},
                       {R"("here")", "bad_field", "'pose' must be an object"}};
  const std::string state_before = robots.at(b.session())["state"];
  for (const bad& c : cases) {
    for (const char* type : {"event", "decide"}) {
      const std::string line = std::string(R"({"type":")") + type + R"(",)" +
                               (std::string(type) == "event" ? R"("event":"find_enemy",)" : "") +
                               R"("pose":)" + c.pose + "}";
      const json r = json::parse(b.request(line));
      EXPECT_EQ(r["ok"], false) << line;
      EXPECT_EQ(r["type"], "error") << line;
      EXPECT_EQ(r["code"], c.code) << line << " -> " << r.dump();
      EXPECT_NE(r["message"].get<std::string>().find(c.names), std::string::npos)
          << line << " -> " << r.dump();
      EXPECT_EQ(r["state_name"], state_before) << line;
    }
  }
  arena = get_json(view.port(), "/api/arena", status);
  robots = robots_by_session(arena);
  EXPECT_EQ(robots.at(b.session())["x"], -3.5);
  EXPECT_EQ(robots.at(b.session())["state"], state_before);

  // A closed session leaves the arena.
  b.close();
  for (int i = 0; i < 200; ++i) {
    arena = get_json(view.port(), "/api/arena", status);
    if (arena["robots"].size() == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_EQ(arena["robots"].size(), 1u);
  view.stop();
  server.stop();
}

TEST(LiveArena, ADcmWithoutTheViewTakesPosesAndIgnoresThem) {
  dcm_server server(
      dcm_server_config{.plant = costed_robot_plant(), .decide = decide_mode::sample});
  server.start();
  tcp_link a("127.0.0.1", server.port());
  a.reset(1);
  a.pose({1, 2, 3});
  EXPECT_TRUE(a.report("start_mission").ok);
  // Still checked: a malformed pose is a malformed request whether or not a view is on.
  const json r = json::parse(a.request(R"({"type":"decide","pose":{"x":1,"y":2}})"));
  EXPECT_EQ(r["code"], "missing_field");
  server.stop();
}

TEST(LiveArena, AFleetOnTheTestBedShowsWhereItsRobotIs) {
  const arena_scenario& world = robot_arena();
  dcm_server server(dcm_server_config{
      .plant = cached_robot_plant(), .decide = decide_mode::uniform, .live = true});
  server.start();
  testbed_live live(http_view_options{}, world);
  std::size_t announced = 0;
  live.on_attach = [&](const std::string& host, std::uint16_t port, std::size_t n) {
    EXPECT_EQ(host, "127.0.0.1");
    EXPECT_NE(port, 0);
    announced = n;
  };
  std::unique_ptr<http_view> view = live.attach(server.model());
  EXPECT_EQ(announced, 1u);
  EXPECT_EQ(live.port(), view->port());

  // One robot: after each mission (its session still open), the arena shows it at the pose
  // of its mission's last report.
  fleet_options fo;
  fo.port = server.port();
  fo.missions = 3;
  fo.seed = 7;
  fo.robots = 1;
  fo.report_pose = true;
  std::vector<json> seen;
  fo.on_progress = [&](std::size_t, std::size_t) {
    int status = 0;
    seen.push_back(get_json(view->port(), "/api/arena", status));
    EXPECT_EQ(status, 200);
  };
  const fleet_run r = run_fleet(world, fo);
  ASSERT_EQ(seen.size(), 3u);
  for (std::size_t k = 0; k < seen.size(); ++k) {
    const json& a = seen[k];
    EXPECT_EQ(a["width"], world.width);
    EXPECT_EQ(a["height"], world.height);
    EXPECT_EQ(a["length_unit"], "cm");
    ASSERT_EQ(a["units"].size(), 2u);
    EXPECT_EQ(a["units"][0]["x"], world.blue.position.x);
    EXPECT_EQ(a["units"][1]["kind"], "pink");
    EXPECT_EQ(a["enemy"]["x"], world.enemy.post.x);
    EXPECT_EQ(a["base"]["radius"], world.base_radius);
    ASSERT_EQ(a["robots"].size(), 1u) << a.dump();
    const json& robot = a["robots"][0];
    const pose last = r.missions[k].event_poses.back();
    EXPECT_EQ(robot["x"], last.x) << "mission " << k;
    EXPECT_EQ(robot["y"], last.y) << "mission " << k;
    EXPECT_EQ(robot["angle"], last.angle) << "mission " << k;
  }
  // The poses do not change the missions.
  fo.report_pose = false;
  fo.on_progress = nullptr;
  const fleet_run without = run_fleet(world, fo);
  for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(without.missions[k].events, r.missions[k].events);
  view.reset();
  server.stop();
}

TEST(LiveArena, TheTestBedsDcmsShareOneAddress) {
  // Two identifications: two DCMs one after the other, the second on the first's port.
  auto live = std::make_shared<testbed_live>(http_view_options{}, robot_arena());
  std::vector<std::uint16_t> ports;
  live->on_attach = [&](const std::string&, std::uint16_t port, std::size_t) {
    ports.push_back(port);
  };
  fleet_engine_options fo;
  fo.robots = 1;
  fo.live = live;
  fleet_engine engine(robot_arena(), cached_robot_plant(), fo);
  engine.identify(2, 3, identify_options{});
  engine.identify(2, 4, identify_options{});
  ASSERT_EQ(ports.size(), 2u);
  EXPECT_EQ(ports[0], ports[1]);
  EXPECT_EQ(live->attached(), 2u);
  {
    // Someone takes the port between two DCMs: the next view binds a free one.
    // A plain listening socket (no SO_REUSEPORT, which cpp-httplib's own sockets set).
    const int squatter = ::socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(squatter, 0);
    sockaddr_in at{};
    at.sin_family = AF_INET;
    at.sin_port = htons(ports[0]);
    at.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::bind(squatter, reinterpret_cast<const sockaddr*>(&at), sizeof at), 0);
    ASSERT_EQ(::listen(squatter, 1), 0);
    engine.identify(2, 5, identify_options{});
    ::close(squatter);
    ASSERT_EQ(ports.size(), 3u);
    EXPECT_NE(ports[2], ports[0]);
    EXPECT_NE(ports[2], 0);
  }
  // Not loopback without auth: refused before anything binds.
  http_view_options far;
  far.host = "0.0.0.0";
  EXPECT_THROW(testbed_live(far, robot_arena()), std::runtime_error);
}

}  // namespace
}  // namespace musel
