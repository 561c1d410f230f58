// The physical test bed end to end: Enki robots against a DCM server over loopback TCP.
// Every test starts its own server on an ephemeral port and stops it; the link timeouts bound
// every wait.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "musel/dcm/client.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/robot/experiment/experiment.hpp"
#include "musel/robot/testbed/testbed.hpp"
#include "musel/supcon/supcon.hpp"

#include "support/models.hpp"
#include "support/robot.hpp"

namespace musel {
namespace {

using namespace fixtures;

std::vector<std::vector<std::string>> events_of(const fleet_run& r) {
  std::vector<std::vector<std::string>> out;
  for (const arena_mission& m : r.missions) out.push_back(m.events);
  return out;
}

fleet_run run_against(dcm_server& server, std::size_t missions, std::uint64_t seed,
                      std::size_t robots) {
  fleet_options o;
  o.port = server.port();
  o.missions = missions;
  o.seed = seed;
  o.robots = robots;
  return run_fleet(robot_arena(), o);
}

TEST(Testbed, MissionsOverTcpEqualMissionsInProcess) {
  // The same sessions behind a socket and behind a function call: identical missions, event
  // for event, under the costs' sampled decisions.
  dcm_server server(
      dcm_server_config{.plant = costed_robot_plant(), .decide = decide_mode::sample});
  server.start();
  const fleet_run tcp = run_against(server, 12, 31, 1);
  server.stop();

  dcm local(dcm_server_config{.plant = costed_robot_plant(), .decide = decide_mode::sample});
  const arena_runner runner(robot_arena());
  ASSERT_EQ(tcp.missions.size(), 12u);
  for (std::size_t i = 0; i < 12; ++i) {
    session_link link(local);
    const arena_mission m = runner.run_mission(link, i, 31);
    EXPECT_EQ(m.events, tcp.missions[i].events) << "mission " << i;
    EXPECT_EQ(m.outcome, tcp.missions[i].outcome);
    EXPECT_DOUBLE_EQ(m.duration, tcp.missions[i].duration);
  }
  EXPECT_EQ(tcp.dcm_errors, 0u);
  // A reset, start_mission and every later event or decision is one round trip.
  std::uint64_t events = 0;
  for (const arena_mission& m : tcp.missions) events += m.events.size();
  EXPECT_GE(tcp.requests, events + tcp.missions.size());
}

TEST(Testbed, TwoRobotsAtOnceGiveTheSameMissionsAsOne) {
  dcm_server server(
      dcm_server_config{.plant = cached_robot_plant(), .decide = decide_mode::uniform});
  server.start();
  const fleet_run one = run_against(server, 16, 5, 1);
  const fleet_run two = run_against(server, 16, 5, 2);
  const fleet_run other_seed = run_against(server, 16, 6, 2);
  server.stop();
  EXPECT_EQ(events_of(one), events_of(two));
  EXPECT_NE(events_of(one), events_of(other_seed));
  for (std::size_t i = 0; i < one.missions.size(); ++i) EXPECT_EQ(two.missions[i].index, i);
  EXPECT_EQ(one.control_steps, two.control_steps);
}

TEST(Testbed, OpenPlantMissionsAreTracesThePlantAccepts) {
  dcm_server server(
      dcm_server_config{.plant = cached_robot_plant(), .decide = decide_mode::uniform});
  server.start();
  const fleet_run r = run_against(server, 30, 11, 2);
  server.stop();
  const mission_statistics s =
      summarize_missions(cached_robot_plant(), robot_arena().events, fleet_named_missions(r), "G");
  EXPECT_EQ(s.missions, 30u);
  EXPECT_EQ(s.unmodelled, 0u);
  EXPECT_EQ(s.returned + s.robots_lost + s.timeouts, 30u);
  const std::vector<mission_trace> t = fleet_traces(r);
  ASSERT_EQ(t.size(), 30u);
  EXPECT_EQ(t.front().events.front(), "start_mission");
  EXPECT_EQ(t.back().line, 30);
}

TEST(Testbed, AServerThatIsNotThereIsDcmUnavailable) {
  std::uint16_t port = 0;
  {
    dcm_server server(
        dcm_server_config{.plant = cached_robot_plant(), .decide = decide_mode::uniform});
    server.start();
    port = server.port();
    server.stop();
  }
  fleet_options o;
  o.port = port;
  o.missions = 2;
  EXPECT_THROW(run_fleet(robot_arena(), o), dcm_unavailable);
}

TEST(Testbed, ARobotBetweenEventsNoticesTheDcmGoingAwayWithinASecond) {
  // The server stops while the robot drives between events: it learns of it by probing the
  // connection, not at its next event; the motors stop and the events so far are kept.
  dcm_server server(
      dcm_server_config{.plant = cached_robot_plant(), .decide = decide_mode::uniform});
  server.start();
  tcp_link link("127.0.0.1", server.port());
  const arena_runner runner(robot_arena());
  std::size_t stopped_at = 0;
  arena_run_options o;
  o.on_step = [&](const arena_frame& f) {
    if (stopped_at == 0 && f.time >= 3.0) {
      stopped_at = static_cast<std::size_t>(std::lround(f.time * robot_arena().control_rate));
      server.stop();
    }
  };
  const arena_mission m = runner.run_mission(link, 0, 4, o);
  ASSERT_GT(stopped_at, 0u);
  EXPECT_TRUE(m.dcm_lost);
  EXPECT_LE(m.control_steps, stopped_at + static_cast<std::size_t>(robot_arena().control_rate) + 1);
  ASSERT_FALSE(m.events.empty());
  EXPECT_EQ(m.events.front(), "start_mission");
  EXPECT_FALSE(link.probe());
}

// A session that the DCM drops after `calls` requests.
class dying_link final : public dcm_link {
 public:
  dying_link(dcm& d, std::size_t calls) : inner_(d), left_(calls) {}
  dcm_reply reset(std::uint64_t seed) override {
    return step([&] { return inner_.reset(seed); });
  }
  dcm_reply report(std::string_view e, std::span<const std::string> offered) override {
    return step([&] { return inner_.report(e, offered); });
  }
  dcm_reply decide(std::span<const std::string> offered) override {
    return step([&] { return inner_.decide(offered); });
  }
  bool probe() override { return left_ > 0; }

 private:
  template <class F>
  dcm_reply step(F f) {
    if (left_ == 0) throw dcm_unavailable("connection closed by the test");
    --left_;
    return f();
  }
  session_link inner_;
  std::size_t left_;
};

TEST(Testbed, TheRobotReconnectsAfterALostDcmAndGoesOnWithTheNextMission) {
  dcm d(dcm_server_config{.plant = cached_robot_plant(), .decide = decide_mode::uniform});
  const arena_runner runner(robot_arena());
  // First session dies after 5 requests, the next connection fails, the third works.
  std::size_t connections = 0;
  auto connect = [&]() -> std::unique_ptr<dcm_link> {
    ++connections;
    if (connections == 1) return std::make_unique<dying_link>(d, 5);
    if (connections == 2) throw dcm_unavailable("connection refused by the test");
    return std::make_unique<session_link>(d);
  };
  std::vector<std::string> notices;
  std::vector<std::size_t> reported;
  robot_options o;
  o.missions = 4;
  o.seed = 12;
  o.reconnect = 3;
  o.reconnect_delay = std::chrono::milliseconds(1);
  o.on_notice = [&](const std::string& n) { notices.push_back(n); };
  o.on_mission = [&](const arena_mission& m) { reported.push_back(m.index); };
  const robot_run r = run_robot(runner, connect, o);
  EXPECT_FALSE(r.dcm_gone);
  EXPECT_EQ(r.dcm_losses, 1u);
  EXPECT_EQ(r.reconnects, 1u);
  EXPECT_EQ(connections, 3u);
  ASSERT_EQ(r.missions.size(), 4u);
  EXPECT_EQ(reported, (std::vector<std::size_t>{0, 1, 2, 3}));
  EXPECT_TRUE(r.missions[0].dcm_lost);
  EXPECT_EQ(r.missions[0].events.size(), 4u);  // reset + 4 events, then the fifth report fails
  // After the reconnect the missions are those of an undisturbed robot.
  for (std::size_t i = 1; i < 4; ++i) {
    session_link fresh(d);
    EXPECT_EQ(r.missions[i].events, runner.run_mission(fresh, i, 12).events) << i;
  }
  ASSERT_EQ(notices.size(), 3u);
  EXPECT_NE(notices[0].find("the DCM went away during mission 0"), std::string::npos);
  EXPECT_NE(notices[1].find("reconnect attempt 1 of 3 failed"), std::string::npos);
  EXPECT_EQ(notices[2], "reconnected (attempt 2 of 3)");
}

TEST(Testbed, WithoutReconnectTheRobotStopsAtTheFirstLoss) {
  dcm d(dcm_server_config{.plant = cached_robot_plant(), .decide = decide_mode::uniform});
  const arena_runner runner(robot_arena());
  robot_options o;
  o.missions = 3;
  const robot_run r = run_robot(
      runner, [&] { return std::make_unique<dying_link>(d, 3); }, o);
  EXPECT_TRUE(r.dcm_gone);
  ASSERT_EQ(r.missions.size(), 1u);
  EXPECT_TRUE(r.missions[0].dcm_lost);
  EXPECT_FALSE(r.missions[0].events.empty());
}

TEST(Testbed, TheExperimentOnPhysicsInMiniature) {
  // The paper's experiment with few missions: the shape of the result, the supervisors
  // plugged into the running DCM, μ of the optimum on top, every mission summarised.
  const automaton s1 = supcon(cached_robot_plant(), example_plant("robot/spec-s1.yaml")).supervisor;
  const automaton s2 = supcon(cached_robot_plant(), example_plant("robot/spec-s2.yaml")).supervisor;
  const std::filesystem::path out = scratch_dir("supervisors");
  testbed_options o;
  o.identify_missions = 80;
  o.evaluate_missions = 12;
  o.seed = 9;
  o.supervisor_dir = out;
  o.snapshot_mission = 3;
  std::vector<std::string> stages;
  o.on_progress = [&](const testbed_progress& p) {
    if (p.total == 0) stages.push_back(p.stage);
  };
  const testbed_result r = run_testbed(robot_arena(), cached_robot_plant(), s1, s2, o);
  ASSERT_EQ(r.ev.rows.size(), 5u);
  const std::vector<std::string> names = {"G", "S1", "S2", "S*", "optimal"};
  for (std::size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(r.ev.rows[i].name, names[i]);
    EXPECT_EQ(r.ev.rows[i].missions, 12u);
    ASSERT_TRUE(r.ev.rows[i].mu_initial);
    EXPECT_LE(*r.ev.rows[i].mu_initial, *r.ev.rows[4].mu_initial + 1e-9) << names[i];
  }
  EXPECT_EQ(r.id.missions, 80u);
  EXPECT_EQ(r.identify_traces.size(), 80u);
  EXPECT_EQ(r.stages.size(), 6u);
  EXPECT_EQ(r.snapshot.index, 3u);
  EXPECT_FALSE(r.snapshot.trajectory.empty());
  ASSERT_EQ(r.supervisor_files.size(), 4u);
  for (const std::string& f : r.supervisor_files) EXPECT_TRUE(std::filesystem::exists(f)) << f;
  // What was handed to the DCM reads back as the synthesised feedback.
  EXPECT_EQ(std::get<state_feedback>(read_supervisor(cached_robot_plant(), out / "optimal.json")),
            r.optimal_rule.policy);
  EXPECT_EQ(stages.front(), "enki identification: 80 open-plant missions");
  // S1 and S2 enable what their specifications allow: decisions the open plant never refuses.
  EXPECT_EQ(r.ev.rows[0].unmodelled, 0u);
}

}  // namespace
}  // namespace musel
