// The DES control module: session logic on the robot model, the JSON-lines protocol, the TCP
// server and client, and hot reload of supervisors.
#include <arpa/inet.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/policy/policy.hpp"
#include "musel/supcon/supcon.hpp"
#include "musel/synth/supervisor.hpp"
#include "musel/synth/synthesize.hpp"

#include "support/models.hpp"
#include "support/process.hpp"

using namespace musel;
using namespace musel::fixtures;
namespace fs = std::filesystem;

namespace {

// S1 of the paper: supcon of the plant and the three written rules.
automaton s1_supervisor(const automaton& plant) {
  automaton s = supcon(plant, example_plant("robot/spec-s1.yaml")).supervisor;
  s.set_name("S1");
  return s;
}

dcm_server_config config(decide_mode mode, std::optional<supervisor> s = {}, std::string name = {},
                         bool costs = true) {
  dcm_server_config c;
  c.plant = costs ? costed_robot_plant() : robot_plant();
  c.initial_supervisor = std::move(s);
  c.supervisor_name = std::move(name);
  c.decide = mode;
  return c;
}

// Drives a session to enemy_found with the battery at medium: start, a battery alert while
// searching, ignore it, then an enemy.
void to_enemy_at_medium(dcm_session& s) {
  s.reset(3);
  for (const char* e : {"start_mission", "battery_medium", "ignore_anomaly", "find_enemy"})
    ASSERT_EQ(s.report(e).error, dcm_error::none) << e << ": " << s.last().message;
  ASSERT_EQ(s.server().plant().state_name(s.plant_state()), "enemy_found|medium|ok");
}

std::vector<std::string> names(const dcm& d, std::span<const event_id> ids) {
  std::vector<std::string> out;
  for (event_id e : ids) out.push_back(d.plant().events().name(e));
  return out;
}

}  // namespace

// --------------------------------------------------------------------------------------------
// Session logic

TEST(DcmSession, AMissionStartAndAnEnemyGiveAFightOrAvoidDecision) {
  dcm d(config(decide_mode::sample));
  session_link link(d);
  dcm_reply r = link.reset(1);
  EXPECT_TRUE(r.ok);
  EXPECT_EQ(r.state_name, "base|full|ok");
  EXPECT_EQ(r.plant_state, d.plant().initial());
  EXPECT_TRUE(r.enabled.empty());
  EXPECT_FALSE(r.decision);
  EXPECT_FALSE(r.supervisor_state);
  r = link.report("start_mission");
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.state_name, "searching|full|ok");
  EXPECT_FALSE(r.decision);
  const std::vector<std::string> offer{"fight_enemy", "avoid_enemy"};
  r = link.report("find_enemy", offer);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.state_name, "enemy_found|full|ok");
  EXPECT_EQ(r.enabled, (std::vector<std::string>{"fight_enemy", "avoid_enemy"}));
  ASSERT_TRUE(r.decision);
  EXPECT_TRUE(*r.decision == "fight_enemy" || *r.decision == "avoid_enemy") << *r.decision;
  // The robot starts the command it was given.
  r = link.report(*r.decision);
  ASSERT_TRUE(r.ok) << r.message;
  EXPECT_TRUE(r.state_name == "fighting|full|ok" || r.state_name == "searching|full|ok");
}

TEST(DcmSession, SampleModeDrawsCommandsInProportionToTheirCosts) {
  dcm d(config(decide_mode::sample));
  dcm_session s(d);
  const double fight = cost_of(d.plant(), "enemy_found|full|ok", "fight_enemy");
  const double avoid = cost_of(d.plant(), "enemy_found|full|ok", "avoid_enemy");
  const double p = fight / (fight + avoid);
  const int n = 20000;
  int fights = 0;
  for (int i = 0; i < n; ++i) {
    s.reset(1000 + i);
    s.report("start_mission");
    const dcm_outcome& o = s.report("find_enemy");
    ASSERT_TRUE(o.decision);
    fights += d.plant().events().name(*o.decision) == "fight_enemy";
  }
  const double se = std::sqrt(p * (1 - p) / n);
  EXPECT_NEAR(static_cast<double>(fights) / n, p, 4 * se) << "p " << p << ", se " << se;
  // A state with two commands of different weight: proceed_to_supply at a blue unit.
  const double proceed = cost_of(d.plant(), "found_blue|full|ok", "proceed_to_supply");
  const double ignore = cost_of(d.plant(), "found_blue|full|ok", "ignore_unit");
  const double q = proceed / (proceed + ignore);
  int proceeds = 0;
  for (int i = 0; i < n; ++i) {
    s.reset(50000 + i);
    s.report("start_mission");
    proceeds +=
        d.plant().events().name(*s.report("find_blue_unit").decision) == "proceed_to_supply";
  }
  EXPECT_NEAR(static_cast<double>(proceeds) / n, q, 4 * std::sqrt(q * (1 - q) / n));
  // An offer of one command leaves no choice.
  const std::vector<std::string_view> only{"avoid_enemy"};
  for (int i = 0; i < 50; ++i) {
    s.reset(i);
    s.report("start_mission");
    EXPECT_EQ(d.plant().events().name(*s.report("find_enemy", only).decision), "avoid_enemy");
  }
}

TEST(DcmSession, UniformModeSpendsOneDrawPerReplyLikeUniformChoice) {
  dcm d(config(decide_mode::uniform, {}, {}, /*costs=*/false));
  dcm_session s(d);
  int fights = 0;
  const int n = 4000;
  for (int i = 0; i < n; ++i) {
    const std::uint64_t seed = 77 + i;
    s.reset(seed);
    s.report("start_mission");
    const dcm_outcome& o = s.report("find_enemy");
    // Replay the documented stream: one draw for the reset, one for start_mission, the third
    // picks among the enabled commands by ascending id.
    std::mt19937_64 rng(seed);
    rng();
    rng();
    const std::vector<event_id> options(s.enabled().begin(), s.enabled().end());
    ASSERT_EQ(o.decision, uniform_choice(options, rng));
    fights += d.plant().events().name(*o.decision) == "fight_enemy";
  }
  EXPECT_NEAR(static_cast<double>(fights) / n, 0.5, 4 * std::sqrt(0.25 / n));
}

// Walks the closed loop at random (the DCM's decision, or any uncontrollable event the plant
// defines) and checks every decision against the argmax of μ computed here from apply() and
// measure(), following the closed-loop state independently of the session.
void check_best_mode(const std::optional<supervisor>& sup, convention conv) {
  dcm_server_config c = config(decide_mode::best, sup, "S");
  c.conv = conv;
  const automaton plant = c.plant;
  dcm d(std::move(c));
  const closed_loop cl = apply(plant, sup ? *sup : supervisor{permissive(plant)}, conv);
  const std::vector<double> mu = measure(cl.loop, {.method = solver_method::direct}).mu;
  dcm_session s(d);
  std::mt19937_64 walk(5);
  std::size_t decisions = 0;
  std::size_t ties = 0;
  for (int mission = 0; mission < 200; ++mission) {
    s.reset(mission);
    state_id x = cl.loop.initial();
    for (int step = 0; step < 40; ++step) {
      ASSERT_EQ(s.plant_state(), cl.plant_state[x]);
      // The argmax over the closed loop's controllable transitions at x.
      std::optional<event_id> want;
      double best = -1e300;
      std::size_t equal = 0;
      for (const auto& t : cl.loop.out(x)) {
        if (t.event >= plant.events().size() || !plant.events().controllable(t.event)) continue;
        if (!want || mu[t.target] > best) {
          want = t.event;
          best = mu[t.target];
          equal = 0;
        } else if (mu[t.target] == best) {
          ++equal;
        }
      }
      ties += equal;
      ASSERT_EQ(s.last().decision, want) << plant.state_name(s.plant_state());
      decisions += want.has_value();
      std::vector<event_id> next;
      if (want) next.push_back(*want);
      for (const auto& t : plant.out(s.plant_state()))
        if (!plant.events().controllable(t.event)) next.push_back(t.event);
      if (next.empty()) break;
      const event_id e = next[walk() % next.size()];
      ASSERT_EQ(s.report(plant.events().name(e)).error, dcm_error::none) << s.last().message;
      x = cl.loop.next(x, e);
      ASSERT_NE(x, no_state);
    }
  }
  EXPECT_GT(decisions, 500u);
  EXPECT_EQ(ties, 0u);  // otherwise the tie rule would need its own check
}

TEST(DcmSession, BestModePicksTheSuccessorOfLargestClosedLoopMu) {
  const automaton plant = costed_robot_plant();
  check_best_mode(std::nullopt, convention::redistribute);
  check_best_mode(supervisor{synthesize(plant).policy}, convention::redistribute);
  check_best_mode(supervisor{s1_supervisor(plant)}, convention::redistribute);
  check_best_mode(supervisor{s1_supervisor(plant)}, convention::selfloop);
}

TEST(DcmSession, AnAutomatonSupervisorRunsBesideThePlantAndDisablesCommands) {
  const automaton plant = costed_robot_plant();
  const automaton s1 = s1_supervisor(plant);
  dcm d(config(decide_mode::sample, supervisor{s1}, "S1"));
  dcm_session s(d);
  ASSERT_TRUE(s.supervisor_state());
  EXPECT_EQ(*s.supervisor_state(), s1.initial());
  to_enemy_at_medium(s);
  // Rule 1: no fight unless the battery is full.
  EXPECT_EQ(names(d, s.enabled()), std::vector<std::string>{"avoid_enemy"});
  EXPECT_EQ(d.plant().events().name(*s.last().decision), "avoid_enemy");
  const state_id before = s.plant_state();
  const std::optional<state_id> sup_before = s.supervisor_state();
  const dcm_outcome& o = s.report("fight_enemy");
  EXPECT_EQ(o.error, dcm_error::disabled_event);
  EXPECT_EQ(o.message,
            "the supervisor 'S1' disables 'fight_enemy' in state 'enemy_found|medium|ok' "
            "(enabled there: avoid_enemy)");
  EXPECT_EQ(s.plant_state(), before);
  EXPECT_EQ(s.supervisor_state(), sup_before);
  EXPECT_EQ(s.reply().enabled, std::vector<std::string>{"avoid_enemy"});
  EXPECT_FALSE(s.reply().decision);
  EXPECT_EQ(s.report("avoid_enemy").error, dcm_error::none);
  EXPECT_EQ(d.plant().state_name(s.plant_state()), "searching|medium|ok");
  // An offer the supervisor enables none of: no decision, the robot waits.
  const std::vector<std::string_view> fight{"fight_enemy"};
  EXPECT_EQ(s.report("find_enemy", fight).error, dcm_error::none);
  EXPECT_FALSE(s.last().decision);
  // State feedback disables the same way.
  const std::vector<std::pair<std::string, std::vector<std::string>>> keep{
      {"enemy_found|full|ok", {"avoid_enemy"}}};
  dcm f(config(decide_mode::uniform, supervisor{state_feedback_from_names(plant, keep)}, "F"));
  dcm_session t(f);
  t.report("start_mission");
  t.report("find_enemy");
  EXPECT_FALSE(t.supervisor_state());
  EXPECT_EQ(t.report("fight_enemy").error, dcm_error::disabled_event);
  EXPECT_EQ(t.report("avoid_enemy").error, dcm_error::none);
}

TEST(DcmSession, RefusedEventsNameWhatIsWrongAndChangeNothing) {
  dcm d(config(decide_mode::sample));
  dcm_session s(d);
  s.reset(9);
  EXPECT_EQ(s.report("find_enemi").error, dcm_error::unknown_event);
  EXPECT_EQ(s.last().message, "unknown event 'find_enemi' (did you mean 'find_enemy'?)");
  EXPECT_EQ(s.report("").error, dcm_error::unknown_event);
  EXPECT_EQ(s.report("find_enemy").error, dcm_error::impossible_event);
  EXPECT_EQ(s.last().message,
            "event 'find_enemy' is not possible in state 'base|full|ok' (possible there: "
            "start_mission)");
  s.report("start_mission");
  const std::vector<std::string_view> typo{"fight_enem"};
  EXPECT_EQ(s.report("find_enemy", typo).error, dcm_error::bad_offer);
  EXPECT_EQ(s.last().message,
            "offered event 'fight_enem' is not a controllable event of the plant (did you mean "
            "'fight_enemy'?)");
  EXPECT_EQ(d.plant().state_name(s.plant_state()), "searching|full|ok");
  const std::vector<std::string_view> outcome{"win_fight"};
  EXPECT_EQ(s.decide(outcome).error, dcm_error::bad_offer);
  EXPECT_NE(s.last().message.find("uncontrollable"), std::string::npos) << s.last().message;
  // Errors draw nothing: a session that saw them decides as one that did not.
  dcm_session clean(d);
  clean.reset(9);
  clean.report("start_mission");
  for (int i = 0; i < 30; ++i) {
    const dcm_outcome a = s.report("find_enemy");
    const dcm_outcome b = clean.report("find_enemy");
    ASSERT_EQ(a.decision, b.decision);
    EXPECT_EQ(s.report("nonsense").error, dcm_error::unknown_event);
    s.report("avoid_enemy");
    clean.report("avoid_enemy");
  }
  EXPECT_EQ(s.stats().counts.errors, 35u);  // 5 before the loop, 30 in it
  EXPECT_EQ(clean.stats().counts.errors, 0u);
}

TEST(DcmSession, ModesThatNeedCostsRefuseAPlantWithoutThem) {
  for (decide_mode m : {decide_mode::sample, decide_mode::best}) {
    try {
      dcm d(config(m, {}, {}, /*costs=*/false));
      ADD_FAILURE() << "no model_error for " << to_string(m);
    } catch (const model_error& e) {
      EXPECT_NE(std::string(e.what()).find("--costs"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("--decide uniform"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(dcm{config(decide_mode::uniform, {}, {}, false)});
  // An automaton supervisor is checked against the plant even without costs.
  EXPECT_NO_THROW((dcm{
      config(decide_mode::uniform, supervisor{s1_supervisor(costed_robot_plant())}, "S1", false)}));
  EXPECT_EQ(parse_decide_mode("best"), decide_mode::best);
  EXPECT_THROW(parse_decide_mode("bets"), model_error);
}

TEST(DcmSession, ANewSupervisorTakesOverAtEachSessionsNextReset) {
  const automaton plant = costed_robot_plant();
  const fs::path scratch = scratch_dir();
  const fs::path s1_file = scratch / "S1.yaml";
  write_file_atomically(s1_file, to_yaml(s1_supervisor(plant)));
  const fs::path bad_file = scratch / "bad.json";
  write_file_atomically(bad_file, R"({"enabled": {"no_such_state": ["fight_enemy"]}})");

  dcm d(config(decide_mode::sample));
  dcm_session s(d);
  EXPECT_EQ(s.generation(), 1u);
  EXPECT_EQ(d.load_supervisor(s1_file), 2u);
  EXPECT_EQ(d.supervisor_name(), "S1");
  // The running mission keeps the open plant: fight is still enabled at medium battery.
  for (const char* e : {"start_mission", "battery_medium", "ignore_anomaly", "find_enemy"})
    s.report(e);
  EXPECT_EQ(names(d, s.enabled()), (std::vector<std::string>{"fight_enemy", "avoid_enemy"}));
  EXPECT_TRUE(s.stats().newer_supervisor_pending);
  to_enemy_at_medium(s);  // resets
  EXPECT_EQ(s.generation(), 2u);
  EXPECT_EQ(s.supervisor_name(), "S1");
  EXPECT_FALSE(s.stats().newer_supervisor_pending);
  EXPECT_EQ(names(d, s.enabled()), std::vector<std::string>{"avoid_enemy"});
  // A bad file leaves the current supervisor in place.
  EXPECT_THROW(d.load_supervisor(bad_file), model_error);
  EXPECT_THROW(d.load_supervisor(scratch / "missing.yaml"), parse_error);
  EXPECT_EQ(d.generation(), 2u);
  EXPECT_EQ(d.supervisor_name(), "S1");
  to_enemy_at_medium(s);
  EXPECT_EQ(names(d, s.enabled()), std::vector<std::string>{"avoid_enemy"});
}

TEST(DcmSession, StatsCountSessionsEventsDecisionsAndErrors) {
  dcm d(config(decide_mode::sample));
  {
    dcm_session a(d);
    dcm_session b(d);
    EXPECT_EQ(a.id(), 1u);
    EXPECT_EQ(b.id(), 2u);
    EXPECT_EQ(d.stats().sessions_open, 2u);
    a.reset(1);
    a.report("start_mission");
    a.report("find_enemy");
    a.report("bogus");
    b.decide();
    const dcm_session_stats sa = a.stats();
    EXPECT_EQ(sa.counts.events, 2u);
    EXPECT_EQ(sa.counts.decisions, 1u);
    EXPECT_EQ(sa.counts.errors, 1u);
    EXPECT_EQ(sa.counts.resets, 1u);
    std::uint64_t decided = 0;
    for (const auto& [name, n] : sa.counts.decided) decided += n;
    EXPECT_EQ(decided, 1u);
    EXPECT_EQ(sa.counts.decided.size(), d.controllable_names().size());
  }
  const dcm_stats st = d.stats();
  EXPECT_EQ(st.sessions_open, 0u);
  EXPECT_EQ(st.sessions_total, 2u);
  EXPECT_EQ(st.counts.events, 2u);
  EXPECT_EQ(st.counts.errors, 1u);
  EXPECT_EQ(st.counts.decisions, 1u);
  EXPECT_EQ(st.generation, 1u);
  EXPECT_EQ(st.supervisor, "");
}

TEST(DcmSession, TheSameSeedGivesTheSameMissionThroughTwoLinks) {
  dcm d(config(decide_mode::sample, supervisor{s1_supervisor(costed_robot_plant())}, "S1"));
  session_link a(d);
  session_link b(d);
  std::mt19937_64 world(1);
  for (int mission = 0; mission < 50; ++mission) {
    dcm_reply ra = a.reset(mission);
    dcm_reply rb = b.reset(mission);
    for (int step = 0; step < 30; ++step) {
      ASSERT_EQ(ra.state_name, rb.state_name);
      ASSERT_EQ(ra.decision, rb.decision);
      ASSERT_EQ(ra.enabled, rb.enabled);
      ASSERT_EQ(ra.supervisor_state, rb.supervisor_state);
      std::vector<std::string> next;
      if (ra.decision) next.push_back(*ra.decision);
      const state_id p = *d.plant().find_state(ra.state_name);
      for (const auto& t : d.plant().out(p))
        if (!d.plant().events().controllable(t.event))
          next.push_back(d.plant().events().name(t.event));
      if (next.empty()) break;
      const std::string e = next[world() % next.size()];
      ra = a.report(e);
      rb = b.report(e);
      ASSERT_TRUE(ra.ok) << ra.message;
    }
  }
}

// --------------------------------------------------------------------------------------------
// The protocol, the TCP server and client (loopback only; every wait is bounded)

namespace {

nlohmann::json parse(const std::string& line) {
  return nlohmann::json::parse(line);
}

std::string code_of(const std::string& line) {
  const nlohmann::json j = parse(line);
  return j.value("type", "") == "error" ? j.value("code", "") : "ok";
}

tcp_link_options quick() {
  tcp_link_options o;
  o.connect_timeout = std::chrono::milliseconds(2000);
  o.timeout = std::chrono::milliseconds(5000);
  return o;
}

// A good request after a bad one must still work.
void expect_usable(tcp_link& link) {
  const nlohmann::json j = parse(link.request(R"({"type":"decide"})"));
  EXPECT_EQ(j.value("type", ""), "state") << j.dump();
}

}  // namespace

TEST(DcmProtocol, AConnectionGreetsAndAnswersWithoutSockets) {
  dcm d(config(decide_mode::sample));
  dcm_connection c(d);
  const nlohmann::json hello = parse(c.greeting());
  EXPECT_EQ(hello["type"], "hello");
  EXPECT_EQ(hello["protocol"], dcm_protocol_version);
  EXPECT_EQ(hello["model"], "robot");
  EXPECT_TRUE(hello["supervisor"].is_null());
  EXPECT_EQ(hello["decide"], "sample");
  EXPECT_EQ(hello["session"], 1);
  EXPECT_EQ(hello["controllable"].size(), 8u);
  EXPECT_EQ(hello["events"].size(), 21u);
  const nlohmann::json r = parse(c.handle(R"({"type":"reset","seed":4,"id":"r1"})"));
  EXPECT_EQ(r["type"], "state");
  EXPECT_EQ(r["ok"], true);
  EXPECT_EQ(r["id"], "r1");
  EXPECT_EQ(r["state_name"], "base|full|ok");
  EXPECT_TRUE(r["decision"].is_null());
  EXPECT_TRUE(r["event"].is_null());
  const nlohmann::json e = parse(c.handle(R"({"type":"event","event":"start_mission","id":7})"));
  EXPECT_EQ(e["event"], "start_mission");
  EXPECT_EQ(e["id"], 7);
  EXPECT_EQ(e["state_name"], "searching|full|ok");
  const nlohmann::json bye = parse(c.handle(R"({"type":"bye"})"));
  EXPECT_EQ(bye["type"], "bye");
  EXPECT_TRUE(c.closing());
}

TEST(DcmProtocol, EveryMalformedRequestGetsItsErrorCodeAndChangesNothing) {
  dcm d(config(decide_mode::sample));
  dcm_connection c(d);
  c.handle(R"({"type":"reset","seed":1})");
  c.handle(R"({"type":"event","event":"start_mission"})");
  const std::vector<std::pair<std::string, std::string>> cases{
      {"not json", "parse_error"},
      {"{\"type\":\"reset\",", "parse_error"},
      {"", "parse_error"},
      {"   ", "parse_error"},
      {"{\"type\":\"event\",\"event\":\"\xff\xfe\"}", "parse_error"},  // not UTF-8
      {R"({"type":"stats","id":1e400})", "parse_error"},               // a number beyond a double
      {R"({"type":"reset","seed":-1e999})", "parse_error"},
      {"[1,2]", "not_an_object"},
      {"\"reset\"", "not_an_object"},
      {"{}", "missing_field"},
      {R"({"type":5})", "bad_field"},
      {R"({"type":"rest"})", "unknown_type"},
      {R"({"type":"reset"})", "missing_field"},
      {R"({"type":"reset","seed":-1})", "bad_field"},
      {R"({"type":"reset","seed":1.5})", "bad_field"},
      {R"({"type":"reset","seed":"1"})", "bad_field"},
      {R"({"type":"reset","seed":18446744073709551616})", "bad_field"},
      {R"({"type":"event"})", "missing_field"},
      {R"({"type":"event","event":3})", "bad_field"},
      {R"({"type":"event","event":"find_enemy","offered":"fight_enemy"})", "bad_field"},
      {R"({"type":"event","event":"find_enemy","offered":[1]})", "bad_field"},
      {R"({"type":"event","event":"find_enemy","offered":["fight"]})", "bad_offer"},
      {R"({"type":"decide","offered":["win_fight"]})", "bad_offer"},
      {R"({"type":"event","event":"find_enemi"})", "unknown_event"},
      {R"({"type":"event","event":"win_fight"})", "impossible_event"},
      {R"({"type":"load"})", "missing_field"},
      {R"({"type":"load","supervisor":"/no/such/file.yaml"})", "load_failed"},
      {R"({"type":"decide","id":{"nested":[1]}})", "bad_field"},
  };
  for (const auto& [line, code] : cases) {
    const nlohmann::json j = parse(c.handle(line));
    EXPECT_EQ(j.value("type", ""), "error") << line;
    EXPECT_EQ(j.value("code", ""), code) << line << " -> " << j.dump();
    EXPECT_EQ(j["ok"], false);
    EXPECT_FALSE(j.value("message", "").empty()) << line;
    // The unchanged state comes with every error.
    EXPECT_EQ(j["state_name"], "searching|full|ok") << line;
    EXPECT_TRUE(j["decision"].is_null());
  }
  EXPECT_EQ(c.session().stats().counts.errors, cases.size());
  // nlohmann's out_of_range.406 for 1e400 is answered as a parse_error, not with its raw text.
  const nlohmann::json big = parse(c.handle(R"({"type":"stats","id":1e400})"));
  EXPECT_EQ(big["message"], "not JSON: number overflow parsing '1e400' (beyond a double)")
      << big.dump();
  EXPECT_EQ(big["code"], "parse_error");
  EXPECT_EQ(parse(c.handle(R"({"type":"rest"})"))["message"],
            "unknown request type 'rest' (did you mean 'reset'?)");
  // A final CR (telnet, Windows) is tolerated; unknown members are ignored.
  const nlohmann::json ok =
      parse(c.handle("{\"type\":\"event\",\"event\":\"find_enemy\",\"x\":1}\r"));
  EXPECT_EQ(ok["type"], "state") << ok.dump();
  EXPECT_EQ(ok["state_name"], "enemy_found|full|ok");
}

TEST(DcmTcp, ARobotConnectsAndRunsAMission) {
  dcm_server srv(config(decide_mode::sample), {.port = 0});
  srv.start();
  ASSERT_NE(srv.port(), 0);
  tcp_link robot("127.0.0.1", srv.port(), quick());
  const nlohmann::json hello = parse(robot.greeting());
  EXPECT_EQ(hello["type"], "hello");
  EXPECT_EQ(robot.session(), 1u);
  EXPECT_TRUE(robot.reset(1).ok);
  EXPECT_EQ(robot.report("start_mission").state_name, "searching|full|ok");
  const std::vector<std::string> offer{"fight_enemy", "avoid_enemy"};
  const dcm_reply r = robot.report("find_enemy", offer);
  ASSERT_TRUE(r.ok) << r.message;
  ASSERT_TRUE(r.decision);
  EXPECT_TRUE(*r.decision == "fight_enemy" || *r.decision == "avoid_enemy");
  const dcm_reply bad = robot.report("win_fight");
  EXPECT_FALSE(bad.ok);
  EXPECT_EQ(bad.error, "impossible_event");
  EXPECT_EQ(bad.state_name, "enemy_found|full|ok");
  EXPECT_EQ(bad.enabled, offer);
  robot.close();
  EXPECT_FALSE(robot.connected());
  EXPECT_THROW(robot.reset(1), dcm_unavailable);
  srv.stop();
  srv.stop();  // twice is fine
}

TEST(DcmTcp, MalformedLinesNeverCloseTheConnection) {
  dcm_server srv(config(decide_mode::sample), {.port = 0, .max_line = 4096});
  srv.start();
  tcp_link link("127.0.0.1", srv.port(), quick());
  link.reset(2);
  for (const std::string& line :
       {std::string("garbage"), std::string(""), std::string("[]"), std::string("{}"),
        std::string("{\"type\":\"event\",\"event\":\"\xc3\x28\"}"),
        std::string(R"({"type":"event","event":"nope"})"), std::string(R"({"type":42})")}) {
    const std::string reply = link.request(line);
    EXPECT_NE(code_of(reply), "ok") << line;
    expect_usable(link);
  }
  // A line over the limit: one error, the rest of the line discarded, then business as usual.
  const std::string huge = std::string(R"({"type":"event","event":")") + std::string(100000, 'a');
  link.send_line(huge + "\"}");
  const nlohmann::json too_long = parse(link.read_line());
  EXPECT_EQ(too_long["code"], "line_too_long");
  EXPECT_EQ(too_long["state_name"], "base|full|ok");
  expect_usable(link);
  // Many lines in one write (pipelining) are answered in order.
  std::string batch;
  for (int i = 0; i < 200; ++i) batch += fmt::format(R"({{"type":"decide","id":{}}})", i) + "\n";
  batch.pop_back();
  link.send_line(batch);
  for (int i = 0; i < 200; ++i) ASSERT_EQ(parse(link.read_line())["id"], i);
  // The typed calls still line up after raw traffic.
  EXPECT_EQ(link.report("start_mission").state_name, "searching|full|ok");
}

TEST(DcmTcp, TwoRobotsHaveIndependentSessions) {
  dcm_server srv(config(decide_mode::sample), {.port = 0});
  srv.start();
  tcp_link a("127.0.0.1", srv.port(), quick());
  tcp_link b("127.0.0.1", srv.port(), quick());
  EXPECT_NE(a.session(), b.session());
  a.reset(1);
  b.reset(1);
  EXPECT_TRUE(a.report("start_mission").ok);
  EXPECT_EQ(b.decide().state_name, "base|full|ok");
  EXPECT_TRUE(b.report("start_mission").ok);
  EXPECT_EQ(a.report("find_enemy").state_name, "enemy_found|full|ok");
  EXPECT_EQ(b.report("find_blue_unit").state_name, "found_blue|full|ok");
  EXPECT_EQ(a.decide().state_name, "enemy_found|full|ok");
  EXPECT_FALSE(b.report("fight_enemy").ok);  // impossible for b, possible for a
  EXPECT_TRUE(a.report("fight_enemy").ok);
}

TEST(DcmTcp, ARobotThatDisconnectsMidMissionFreesItsSession) {
  dcm_server srv(config(decide_mode::sample), {.port = 0});
  srv.start();
  tcp_link watcher("127.0.0.1", srv.port(), quick());
  auto open_sessions = [&] {
    return parse(watcher.request(R"({"type":"stats"})"))["server"]["sessions_open"].get<int>();
  };
  {
    tcp_link robot("127.0.0.1", srv.port(), quick());
    robot.reset(1);
    robot.report("start_mission");
    EXPECT_EQ(open_sessions(), 2);
  }  // dropped without "bye"
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  int open = 2;
  while ((open = open_sessions()) != 1 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_EQ(open, 1);
  EXPECT_EQ(srv.model().stats().sessions_total, 2u);
}

TEST(DcmTcp, ALoadedSupervisorTakesOverAtTheNextReset) {
  const automaton plant = costed_robot_plant();
  const fs::path scratch = scratch_dir();
  const fs::path s1_file = scratch / "S1.yaml";
  write_file_atomically(s1_file, to_yaml(s1_supervisor(plant)));
  const fs::path bad_file = scratch / "bad.yaml";
  write_file_atomically(bad_file, "musel: 1\nname: x\nevents:\n  - {name: serch}\nautomata: [\n");
  dcm_server srv(config(decide_mode::sample), {.port = 0, .load = {.folder = scratch}});
  srv.start();
  tcp_link robot("127.0.0.1", srv.port(), quick());
  tcp_link other("127.0.0.1", srv.port(), quick());
  const nlohmann::json loaded =
      parse(other.request(nlohmann::json{{"type", "load"}, {"supervisor", "S1.yaml"}}.dump()));
  EXPECT_EQ(loaded["type"], "loaded") << loaded.dump();
  EXPECT_EQ(loaded["supervisor"], "S1");
  EXPECT_EQ(loaded["generation"], 2);
  // The mission under way keeps the open plant.
  for (const char* e : {"start_mission", "battery_medium", "ignore_anomaly"})
    ASSERT_TRUE(robot.report(e).ok);
  EXPECT_EQ(robot.report("find_enemy").enabled,
            (std::vector<std::string>{"fight_enemy", "avoid_enemy"}));
  robot.reset(1);
  for (const char* e : {"start_mission", "battery_medium", "ignore_anomaly"})
    ASSERT_TRUE(robot.report(e).ok);
  dcm_reply r = robot.report("find_enemy");
  EXPECT_EQ(r.enabled, std::vector<std::string>{"avoid_enemy"});
  EXPECT_EQ(r.decision, "avoid_enemy");
  EXPECT_TRUE(r.supervisor_state.has_value());
  EXPECT_EQ(robot.report("fight_enemy").error, "disabled_event");
  // A bad file: load_failed saying where (not what: a file's content is not quoted), S1 stays.
  const nlohmann::json failed =
      parse(other.request(nlohmann::json{{"type", "load"}, {"supervisor", "bad.yaml"}}.dump()));
  EXPECT_EQ(failed["code"], "load_failed");
  EXPECT_EQ(failed["message"],
            "'bad.yaml' is not a supervisor file: malformed at line 6 (details in the server's "
            "log)")
      << failed.dump();
  const nlohmann::json stats = parse(other.request(R"({"type":"stats"})"));
  EXPECT_EQ(stats["server"]["supervisor"], "S1");
  EXPECT_EQ(stats["server"]["generation"], 2);
  EXPECT_EQ(stats["session"]["newer_supervisor_pending"], true);  // `other` never reset
  // A server started without loading refuses.
  dcm_server locked(config(decide_mode::sample), {.port = 0, .allow_load = false});
  locked.start();
  tcp_link l("127.0.0.1", locked.port(), quick());
  EXPECT_EQ(code_of(l.request(nlohmann::json{{"type", "load"}, {"supervisor", "S1.yaml"}}.dump())),
            "load_failed");
}

TEST(DcmTcp, TheSameSeedGivesTheSameDecisionsInProcessAndOverTcp) {
  auto d = std::make_shared<dcm>(
      config(decide_mode::sample, supervisor{s1_supervisor(costed_robot_plant())}, "S1"));
  dcm_server srv(d, {.port = 0});
  srv.start();
  tcp_link remote("127.0.0.1", srv.port(), quick());
  session_link local(*d);
  std::mt19937_64 world(3);
  std::size_t decisions = 0;
  for (int mission = 0; mission < 20; ++mission) {
    dcm_reply a = local.reset(100 + mission);
    dcm_reply b = remote.reset(100 + mission);
    for (int step = 0; step < 25; ++step) {
      ASSERT_EQ(a.ok, b.ok);
      ASSERT_EQ(a.state_name, b.state_name);
      ASSERT_EQ(a.plant_state, b.plant_state);
      ASSERT_EQ(a.supervisor_state, b.supervisor_state);
      ASSERT_EQ(a.enabled, b.enabled);
      ASSERT_EQ(a.decision, b.decision);
      decisions += a.decision.has_value();
      std::vector<std::string> next;
      if (a.decision) next.push_back(*a.decision);
      for (const auto& t : d->plant().out(static_cast<state_id>(a.plant_state)))
        if (!d->plant().events().controllable(t.event))
          next.push_back(d->plant().events().name(t.event));
      if (next.empty()) break;
      const std::string e = next[world() % next.size()];
      a = local.report(e);
      b = remote.report(e);
    }
  }
  EXPECT_GT(decisions, 20u);
}

TEST(DcmTcp, AnUnreachableOrSilentServerThrowsDcmUnavailable) {
  // Nothing listens on a port just released.
  std::uint16_t port = 0;
  {
    dcm_server srv(config(decide_mode::uniform, {}, {}, false), {.port = 0});
    srv.start();
    port = srv.port();
  }
  EXPECT_THROW(tcp_link("127.0.0.1", port, quick()), dcm_unavailable);
  // A listener that never greets: the connect timeout fires.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  ASSERT_EQ(::listen(fd, 4), 0);
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  tcp_link_options o;
  o.connect_timeout = std::chrono::milliseconds(200);
  // What ends the wait is the connect timeout of these options (not the default of 5 s, nor
  // the greeting of some server): the error says so.
  const std::uint16_t silent = ntohs(addr.sin_port);
  try {
    const tcp_link link("127.0.0.1", silent, o);
    ADD_FAILURE() << "a listener that never greets gave a link";
  } catch (const dcm_unavailable& e) {
    EXPECT_EQ(std::string(e.what()),
              fmt::format("DCM at 127.0.0.1:{}: no answer within 200 ms (reading)", silent));
  }
  ::close(fd);
  // A server that stops under a connected robot.
  auto srv = std::make_unique<dcm_server>(config(decide_mode::uniform, {}, {}, false),
                                          dcm_server_options{.port = 0});
  srv->start();
  tcp_link robot("127.0.0.1", srv->port(), quick());
  EXPECT_TRUE(robot.reset(1).ok);
  srv->stop();
  EXPECT_THROW(robot.report("start_mission"), dcm_unavailable);
  EXPECT_FALSE(robot.connected());
}

TEST(DcmTcp, AClientThatNeverReadsIsThrottledAndLosesNoReply) {
  // A client pipelines 20 000 requests without reading. The server stops reading from it
  // once its unsent replies pass the bound (4 KiB here), so they cannot pile up without end;
  // another robot is served meanwhile; when the first client reads, every reply is there,
  // in order.
  dcm_server srv(config(decide_mode::sample), {.port = 0, .max_pending_output = 4096});
  srv.start();
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  // A small receive window: the server's replies back up into its own buffers quickly.
  const int window = 4096;
  ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &window, sizeof window);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = htons(srv.port());
  ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  timeval tv{10, 0};  // bounds every blocking call below
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  const int n = 20000;
  std::atomic<int> sent{0};
  std::atomic<bool> stalled{false};  // a send found the connection full
  std::atomic<bool> finished{false};
  // 1 KiB a request (unknown members are ignored) and a stats reply each: 20 MiB each way,
  // more than the kernel's socket buffers hold, so the sender must stall while the server
  // holds back. Sends do not block: a full connection is seen (EAGAIN), then waited out.
  const std::string pad(1000, 'x');
  std::thread flood([&] {
    std::string line;
    for (int i = 0; i < n; ++i) {
      line = fmt::format("{{\"type\":\"stats\",\"id\":{},\"pad\":\"{}\"}}\n", i, pad);
      std::size_t done = 0;
      while (done < line.size()) {
        const ssize_t k =
            ::send(fd, line.data() + done, line.size() - done, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (k > 0) {
          done += static_cast<std::size_t>(k);
        } else if (k < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
          stalled = true;
          pollfd p{fd, POLLOUT, 0};
          if (::poll(&p, 1, 10000) <= 0) break;  // no room for 10 s: give up
        } else if (!(k < 0 && errno == EINTR)) {
          break;
        }
      }
      if (done < line.size()) break;
      ++sent;
    }
    finished = true;
  });
  // However a test below ends, the flood ends too: a shut socket fails its sends and polls.
  struct stop_flood {
    std::thread& t;
    int fd;
    ~stop_flood() {
      if (!t.joinable()) return;
      ::shutdown(fd, SHUT_RDWR);
      t.join();
    }
  } stop{flood, fd};
  // The flood stalls against the server's bound and the kernel's buffers (a bounded wait for
  // that state; the ctest timeout bounds the test as a whole)...
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!stalled && !finished && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_TRUE(stalled.load()) << "the connection never filled up: " << sent.load() << " of " << n
                              << " requests sent";
  // ...and stays stalled while another robot is served.
  tcp_link other("127.0.0.1", srv.port(), quick());
  EXPECT_TRUE(other.reset(3).ok);
  EXPECT_TRUE(other.report("start_mission").ok);
  EXPECT_LT(sent.load(), n);
  // Reading drains it: the greeting, then one reply per request, in order.
  std::string buffer;
  int replies = -1;  // the greeting comes first
  char chunk[65536];
  while (replies < n) {
    const ssize_t got = ::recv(fd, chunk, sizeof chunk, 0);
    ASSERT_GT(got, 0) << "after " << replies << " replies";
    buffer.append(chunk, static_cast<std::size_t>(got));
    std::size_t start = 0, nl;
    while ((nl = buffer.find('\n', start)) != std::string::npos) {
      if (replies >= 0) {
        const auto j = nlohmann::json::parse(buffer.substr(start, nl - start));
        ASSERT_EQ(j.at("type"), "stats");
        ASSERT_EQ(j.at("id"), replies);
      }
      ++replies;
      start = nl + 1;
    }
    buffer.erase(0, start);
  }
  flood.join();
  EXPECT_EQ(sent.load(), n);
  EXPECT_EQ(replies, n);
  ::close(fd);
}

TEST(DcmTcp, ABusyPortAndAFullServerAreReported) {
  dcm_server a(config(decide_mode::uniform, {}, {}, false), {.port = 0, .max_sessions = 1});
  a.start();
  dcm_server b(config(decide_mode::uniform, {}, {}, false), {.port = a.port()});
  try {
    b.start();
    ADD_FAILURE() << "two servers on one port";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(fmt::format("cannot listen on 127.0.0.1:{}", a.port())),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("in use"), std::string::npos) << e.what();
  }
  tcp_link first("127.0.0.1", a.port(), quick());
  try {
    tcp_link second("127.0.0.1", a.port(), quick());
    ADD_FAILURE() << "a second session beyond max_sessions";
  } catch (const dcm_unavailable& e) {
    EXPECT_NE(std::string(e.what()).find("limit"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(first.reset(1).ok);
}

TEST(DcmTcp, StopAfterSessionsEndsTheServerByItself) {
  std::vector<std::string> log;
  std::mutex m;
  dcm_server srv(config(decide_mode::uniform, {}, {}, false),
                 {.port = 0, .stop_after_sessions = 2, .log = [&](std::string_view line) {
                    std::lock_guard lock(m);
                    log.emplace_back(line);
                  }});
  srv.start();
  for (int i = 0; i < 2; ++i) {
    tcp_link robot("127.0.0.1", srv.port(), quick());
    robot.reset(i);
    robot.close();
  }
  EXPECT_TRUE(srv.wait_for(std::chrono::seconds(3)));
  std::lock_guard lock(m);
  ASSERT_GE(log.size(), 4u);
  EXPECT_EQ(log[0].rfind("session 1 opened (127.0.0.1:", 0), 0u) << log[0];
  EXPECT_NE(std::find_if(log.begin(), log.end(),
                         [](const std::string& l) { return l.starts_with("session 2 closed"); }),
            log.end());
}

TEST(DcmTcp, TenThousandRoundTripsOverLoopbackAreAllAnsweredInOrder) {
  // Their speed is bench_testbed's (bench/README.md); here every one must be answered, in
  // order, with the state it leads to.
  dcm_server srv(config(decide_mode::sample), {.port = 0});
  srv.start();
  tcp_link robot("127.0.0.1", srv.port(), quick());
  robot.reset(1);
  robot.report("start_mission");
  const int n = 10000;
  for (int i = 0; i < n / 2; ++i) {
    const dcm_reply a = robot.report("find_enemy");
    ASSERT_TRUE(a.ok);
    ASSERT_TRUE(a.decision);
    ASSERT_EQ(a.state_name.rfind("enemy_found", 0), 0u) << a.state_name;
    const dcm_reply b = robot.report("avoid_enemy");
    ASSERT_TRUE(b.ok);
    ASSERT_EQ(b.state_name.rfind("searching", 0), 0u) << b.state_name;
  }
  EXPECT_EQ(srv.model().stats().counts.events, static_cast<std::uint64_t>(n + 1));
}

TEST(DcmCli, MuselServeListensAnswersAndExitsAfterItsSessions) {
  const fs::path musel = musel_binary();
  if (!fs::exists(musel)) GTEST_SKIP() << "no musel binary at " << musel;
  const served s =
      spawn_serve(musel, {"--model", robot_file("plant.yaml"), "--costs", robot_file("costs.csv"),
                          "--port", "0", "--sessions", "1", "--quiet"});
  ASSERT_GT(s.pid, 0);
  const std::string prefix = "musel serve: listening on 127.0.0.1:";
  if (s.first_line.rfind(prefix, 0) != 0) {
    await_exit(s.pid, 0);
    FAIL() << s.first_line;
  }
  const int port = std::stoi(s.first_line.substr(prefix.size()));
  EXPECT_NE(s.first_line.find("(model robot, supervisor none, decide sample)"), std::string::npos)
      << s.first_line;
  {
    tcp_link robot("127.0.0.1", static_cast<std::uint16_t>(port), quick());
    EXPECT_TRUE(robot.reset(1).ok);
    EXPECT_EQ(robot.report("start_mission").state_name, "searching|full|ok");
    robot.close();
  }
  const std::optional<int> status = await_exit(s.pid, 10);
  ASSERT_TRUE(status) << "musel serve did not exit after its session";
  ASSERT_TRUE(WIFEXITED(*status));
  EXPECT_EQ(WEXITSTATUS(*status), 0);
}

TEST(DcmCli, MuselServeStopsCleanlyOnSigterm) {
  const fs::path musel = musel_binary();
  if (!fs::exists(musel)) GTEST_SKIP() << "no musel binary at " << musel;
  const served s = spawn_serve(
      musel, {"--model", robot_file("plant.yaml"), "--decide", "uniform", "--json", "--quiet"});
  ASSERT_GT(s.pid, 0);
  nlohmann::json j = nlohmann::json::parse(s.first_line, nullptr, false);
  if (j.is_discarded()) {
    await_exit(s.pid, 0);
    FAIL() << "not one JSON line: " << s.first_line;
  }
  EXPECT_EQ(j["host"], "127.0.0.1");
  EXPECT_EQ(j["decide"], "uniform");
  tcp_link robot("127.0.0.1", j["port"].get<std::uint16_t>(), quick());
  EXPECT_TRUE(robot.reset(1).ok);
  ::kill(s.pid, SIGTERM);
  const std::optional<int> status = await_exit(s.pid, 10);
  ASSERT_TRUE(status) << "musel serve ignored SIGTERM";
  ASSERT_TRUE(WIFEXITED(*status));
  EXPECT_EQ(WEXITSTATUS(*status), 0);
  EXPECT_THROW(robot.report("start_mission"), dcm_unavailable);
}
