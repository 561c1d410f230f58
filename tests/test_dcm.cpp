// The DES control module: session logic on the robot model, the JSON-lines protocol, the TCP
// server and client, and hot reload of supervisors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/sim/policy.hpp"
#include "musel/supcon/supcon.hpp"
#include "musel/synth/supervisor.hpp"
#include "musel/synth/synthesize.hpp"

using namespace musel;
namespace fs = std::filesystem;

namespace {

const std::string dir = std::string(MUSEL_SOURCE_DIR) + "/examples/robot/";

automaton robot_plant(bool costs = true) {
  automaton g = build_plant(read_model(dir + "plant.yaml"));
  if (costs) apply_costs(g, read_costs_csv(dir + "costs.csv"));
  return g;
}

// S1 of the paper: supcon of the plant and the three written rules.
automaton s1_supervisor(const automaton& plant) {
  automaton s = supcon(plant, build_plant(read_model(dir + "spec-s1.yaml"))).supervisor;
  s.set_name("S1");
  return s;
}

dcm_server_config config(decide_mode mode, std::optional<supervisor> s = {}, std::string name = {},
                         bool costs = true) {
  dcm_server_config c;
  c.plant = robot_plant(costs);
  c.initial_supervisor = std::move(s);
  c.supervisor_name = std::move(name);
  c.decide = mode;
  return c;
}

fs::path scratch(const std::string& name) {
  fs::path p = fs::path(MUSEL_BINARY_DIR) / "test-scratch" / "dcm";
  fs::create_directories(p);
  return p / name;
}

double cost_of(const automaton& g, const std::string& state, const std::string& event) {
  const state_id s = *g.find_state(state);
  return g.costs()[g.find_transition(s, *g.events().find(event))];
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

TEST(dcm_session, a_mission_start_and_an_enemy_give_a_fight_or_avoid_decision) {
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

TEST(dcm_session, sample_mode_draws_commands_in_proportion_to_their_costs) {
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

TEST(dcm_session, uniform_mode_spends_one_draw_per_reply_like_uniform_choice) {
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

TEST(dcm_session, best_mode_picks_the_successor_of_largest_closed_loop_mu) {
  const automaton plant = robot_plant();
  check_best_mode(std::nullopt, convention::redistribute);
  check_best_mode(supervisor{synthesize(plant).policy}, convention::redistribute);
  check_best_mode(supervisor{s1_supervisor(plant)}, convention::redistribute);
  check_best_mode(supervisor{s1_supervisor(plant)}, convention::selfloop);
}

TEST(dcm_session, an_automaton_supervisor_runs_beside_the_plant_and_disables_commands) {
  const automaton plant = robot_plant();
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

TEST(dcm_session, refused_events_name_what_is_wrong_and_change_nothing) {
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

TEST(dcm_session, modes_that_need_costs_refuse_a_plant_without_them) {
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
  EXPECT_NO_THROW(
      (dcm{config(decide_mode::uniform, supervisor{s1_supervisor(robot_plant())}, "S1", false)}));
  EXPECT_EQ(parse_decide_mode("best"), decide_mode::best);
  EXPECT_THROW(parse_decide_mode("bets"), model_error);
}

TEST(dcm_session, a_new_supervisor_takes_over_at_each_sessions_next_reset) {
  const automaton plant = robot_plant();
  const fs::path s1_file = scratch("S1.yaml");
  write_file_atomically(s1_file, to_yaml(s1_supervisor(plant)));
  const fs::path bad_file = scratch("bad.json");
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
  EXPECT_THROW(d.load_supervisor(scratch("missing.yaml")), parse_error);
  EXPECT_EQ(d.generation(), 2u);
  EXPECT_EQ(d.supervisor_name(), "S1");
  to_enemy_at_medium(s);
  EXPECT_EQ(names(d, s.enabled()), std::vector<std::string>{"avoid_enemy"});
}

TEST(dcm_session, stats_count_sessions_events_decisions_and_errors) {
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

TEST(dcm_session, the_same_seed_gives_the_same_mission_through_two_links) {
  dcm d(config(decide_mode::sample, supervisor{s1_supervisor(robot_plant())}, "S1"));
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
