// The adaptive DCM (dcm/adaptation.hpp, docs/adaptation.md): its estimate is identify()'s on
// the same events; a drift is redesigned within the delay the test predicts and a stationary
// environment stays within the false-redesign budget; requests are answered while a redesign
// runs; the journal keeps every counted mission across a restart, refuses another model and
// another server, and cuts a torn or corrupt tail; a failed redesign keeps the old supervisor.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <random>
#include <thread>

#include "musel/dcm/client.hpp"
#include "musel/dcm/protocol.hpp"
#include "musel/dcm/server.hpp"
#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/identify/identify.hpp"
#include "musel/identify/traces.hpp"
#include "musel/synth/synthesize.hpp"
#include "support/models.hpp"
#include "support/process.hpp"

namespace {

using namespace musel;
using namespace musel::fixtures;

// home --go_risky (c)--> risky --win--> good (+1), --lose--> bad (−1); home --go_safe (c)-->
// safe --calm--> fine (+0.3); good, bad and fine go back home. θ = 0.1. With win at 0.72
// (a win 4 times in 5) risky is the optimum; with 0.27 (3 in 10), safe is.
constexpr double theta = 0.1;

automaton gamble(double win_cost) {
  auto events = std::make_shared<event_table>();
  const event_id risky_e = events->add("go_risky", true), safe_e = events->add("go_safe", true);
  const event_id win = events->add("win", false), lose = events->add("lose", false);
  const event_id calm = events->add("calm", false), back = events->add("back", false);
  automaton_builder b(events, "gamble");
  const state_id home = b.add_state("home"), risky = b.add_state("risky"),
                 safe = b.add_state("safe"), good = b.add_state("good", 1.0),
                 bad = b.add_state("bad", -1.0), fine = b.add_state("fine", 0.3);
  b.set_initial(home);
  b.add_transition(home, risky_e, risky, 0.45);
  b.add_transition(home, safe_e, safe, 0.45);
  b.add_transition(risky, win, good, win_cost);
  b.add_transition(risky, lose, bad, 0.9 - win_cost);
  b.add_transition(safe, calm, fine, 0.9);
  for (state_id q : {good, bad, fine}) b.add_transition(q, back, home, 0.9);
  return std::move(b).build();
}

state_feedback optimum(const automaton& g) {
  return synthesize(g).policy;
}

bool enables(const automaton& g, const state_feedback& f, const std::string& event) {
  const std::size_t t = g.find_transition(*g.find_state("home"), *g.events().find(event));
  return f.enabled[t] != 0;
}

// One mission of the gamble world, P(win) = p_win, through `link`: the DCM decides at home.
void gamble_mission(dcm_link& link, std::uint64_t seed, double p_win, std::mt19937_64& world) {
  dcm_reply r = link.reset(seed);
  ASSERT_TRUE(r.decision.has_value());
  r = link.report(*r.decision);
  ASSERT_TRUE(r.ok) << r.message;
  std::bernoulli_distribution win(p_win);
  if (r.state_name == "risky")
    r = link.report(win(world) ? "win" : "lose");
  else
    r = link.report("calm");
  ASSERT_TRUE(r.ok) << r.message;
  r = link.report("back");
  ASSERT_TRUE(r.ok) << r.message;
}

adaptation_options gamble_options() {
  adaptation_options o;
  o.window = 200;
  o.theta = theta;
  o.drift = {.epsilon = 0.05, .delta = 0.05, .min_visits = 100, .tests_per_window = 10};
  o.synchronous = true;
  return o;
}

dcm_server_config gamble_config(double win_cost, adaptation_options o) {
  dcm_server_config c;
  c.plant = gamble(win_cost);
  c.initial_supervisor = optimum(c.plant);
  c.supervisor_name = "S*";
  c.adapt = std::move(o);
  return c;
}

TEST(Adaptation, TheEstimateIsIdentifyOnTheSameEvents) {
  // Walks of the robot plant, end to end as one stream of events (an impossible event at each
  // seam counts into θ, in both), reported to one session of an adaptive DCM that never forgets.
  const automaton g = costed_robot_plant();
  mission_trace all;
  for (const mission_trace& w : sample_walks(g, 300, 23))
    all.events.insert(all.events.end(), w.events.begin(), w.events.end());
  identify_options io;
  const identification id = identify(g, {all}, io);

  dcm_server_config c;
  c.plant = g;
  c.decide = decide_mode::uniform;
  adaptation_options o;
  o.window = 0;
  o.theta = io.theta;
  o.synchronous = true;
  o.drift.min_visits = 1u << 30;  // nothing tested: no redesign may forget anything
  c.adapt = o;
  dcm d(std::move(c));
  {
    session_link link(d);
    for (const std::string& e : all.events) link.report(e);
  }  // the session's end ends its mission
  const adaptation_status s = d.adaptation();
  EXPECT_EQ(s.missions, 1u);
  EXPECT_EQ(s.events, all.events.size());
  ASSERT_EQ(s.estimate.size(), g.num_transitions());
  const auto costs = id.plant.costs();
  for (state_id q = 0; q < g.num_states(); ++q) {
    EXPECT_EQ(s.visits[q], id.visits[q]) << g.state_name(q);
    if (id.visits[q] == 0) continue;  // identify() gives the fallback there, the DCM 0
    for (std::size_t t = g.offsets()[q]; t < g.offsets()[q + 1]; ++t)
      EXPECT_EQ(s.estimate[t], costs[t]) << g.state_name(q);  // to the bit
  }
}

// Missions from the change to the first redesign, or -1 when none came within `after`.
struct drift_run {
  long delay = -1;
  std::size_t redesigns = 0;
  double alpha_spent = 0.0;
  bool safe_after = false;
};

drift_run run_gamble(std::uint64_t seed, std::size_t before, std::size_t after, double p_before,
                     double p_after) {
  dcm d(gamble_config(0.9 * p_before, gamble_options()));
  session_link link(d);
  std::mt19937_64 world(seed);
  drift_run r;
  for (std::size_t i = 0; i < before + after; ++i) {
    gamble_mission(link, seed * 100000 + i, i < before ? p_before : p_after, world);
    const adaptation_status s = d.adaptation();
    if (r.delay < 0 && i >= before && !s.redesigns.empty())
      r.delay = static_cast<long>(i + 1 - before);
  }
  link.reset(0);  // the last mission is counted
  const adaptation_status s = d.adaptation();
  r.redesigns = s.redesigns.size();
  r.alpha_spent = s.alpha_spent;
  return r;
}

TEST(Adaptation, ADriftIsRedesignedWithinThePredictedDelay) {
  // At risky the win estimate moves from 0.72 to 0.27 (Δ = 0.45). With W = 200 recent visits,
  // M = 7 outcomes, k = 10 tests per window: h = 0.9·sqrt(ln(2kM/δ)/(2W)) = 0.1268, so the
  // window's mean crosses ε + h = 0.177 after k* = W(ε + h)/Δ = 79 new visits (one per mission
  // while risky is enabled), and the next test (every W/k = 20 visits) sees it: a delay in
  // (79, 99], ± the window's noise (sd ≈ 0.9·sqrt(p(1−p)/W)·W/Δ ≈ 13 visits).
  const double h = 0.9 * std::sqrt(std::log(2.0 * 10 * 7 / 0.05) / (2.0 * 200));
  const double k_star = 200 * (0.05 + h) / 0.45;
  ASSERT_NEAR(k_star, 78.6, 0.5);
  for (std::uint64_t seed : {1, 2, 3, 4, 5}) {
    dcm d(gamble_config(0.72, gamble_options()));
    EXPECT_TRUE(enables(d.plant(), optimum(d.plant()), "go_risky"));
    const drift_run r = run_gamble(seed, 400, 400, 0.8, 0.3);
    ASSERT_GE(r.delay, 0) << "seed " << seed << ": no redesign within 400 missions";
    EXPECT_GE(r.delay, k_star - 40) << "seed " << seed;
    EXPECT_LE(r.delay, k_star + 20 + 40) << "seed " << seed;
    // One redesign, to safe; after it risky is never chosen, so nothing moves again.
    EXPECT_EQ(r.redesigns, 1u) << "seed " << seed;
    std::cout << "[ drift ] seed " << seed << ": redesigned " << r.delay
              << " missions after the change (k* = " << k_star << ")\n";
  }
}

TEST(Adaptation, AStationaryWorldStaysWithinTheFalseRedesignBudget) {
  // The budget: every test spends α = δ·m(q)/(kM), and Σα bounds the expected number of false
  // redesigns (a union bound over every test). A run of 2000 missions tests home and risky
  // about 95 times each, good 75 and bad 15 times, spending (95·1 + 95·2 + 75 + 15)·δ/(kM) =
  // 0.27 with M = 7: about 2.7 over 10 seeded runs, against which the test checks the count.
  double budget = 0.0;
  std::size_t false_redesigns = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    const drift_run r = run_gamble(seed, 2000, 0, 0.8, 0.8);
    budget += r.alpha_spent;
    false_redesigns += r.redesigns;
  }
  EXPECT_NEAR(budget, 2.7, 0.2);  // the tests did run, as often as the schedule says
  EXPECT_LE(static_cast<double>(false_redesigns), budget);
  std::cout << "[ stationary ] 10 x 2000 missions: " << false_redesigns
            << " false redesigns, budget " << budget << '\n';
}

// The gamble with a road home that the model cannot tell apart: every branch comes back
// through `road` (smooth → home, bumpy → dent (−0.2) → home), and in the world the road is
// smooth 8 times in 10 after risky but 2 in 10 after safe. `road` is not Markov: what it
// shows depends on the supervisor. The model says smooth 0.45, bumpy 0.45.
automaton gamble_road(double win_cost) {
  auto events = std::make_shared<event_table>();
  const event_id risky_e = events->add("go_risky", true), safe_e = events->add("go_safe", true);
  const event_id win = events->add("win", false), lose = events->add("lose", false);
  const event_id calm = events->add("calm", false), back = events->add("back", false);
  const event_id smooth = events->add("smooth", false), bumpy = events->add("bumpy", false);
  automaton_builder b(events, "gamble-road");
  const state_id home = b.add_state("home"), risky = b.add_state("risky"),
                 safe = b.add_state("safe"), good = b.add_state("good", 1.0),
                 bad = b.add_state("bad", -1.0), fine = b.add_state("fine", 0.3),
                 road = b.add_state("road"), dent = b.add_state("dent", -0.2);
  b.set_initial(home);
  b.add_transition(home, risky_e, risky, 0.45);
  b.add_transition(home, safe_e, safe, 0.45);
  b.add_transition(risky, win, good, win_cost);
  b.add_transition(risky, lose, bad, 0.9 - win_cost);
  b.add_transition(safe, calm, fine, 0.9);
  for (state_id q : {good, bad, fine}) b.add_transition(q, back, road, 0.9);
  b.add_transition(road, smooth, home, 0.45);
  b.add_transition(road, bumpy, dent, 0.45);
  b.add_transition(dent, back, home, 0.9);
  return std::move(b).build();
}

// One mission of the road world: P(win) = p_win, P(smooth) = smooth_after_risky or
// smooth_after_safe by the branch taken.
void road_mission(dcm_link& link, std::uint64_t seed, double p_win, double smooth_after_risky,
                  double smooth_after_safe, std::mt19937_64& world) {
  dcm_reply r = link.reset(seed);
  ASSERT_TRUE(r.decision.has_value());
  r = link.report(*r.decision);
  ASSERT_TRUE(r.ok) << r.message;
  const bool risky = r.state_name == "risky";
  if (risky)
    r = link.report(std::bernoulli_distribution(p_win)(world) ? "win" : "lose");
  else
    r = link.report("calm");
  ASSERT_TRUE(r.ok) << r.message;
  r = link.report("back");
  ASSERT_EQ(r.state_name, "road");
  const double p = risky ? smooth_after_risky : smooth_after_safe;
  if (std::bernoulli_distribution(p)(world)) {
    r = link.report("smooth");
  } else {
    r = link.report("bumpy");
    ASSERT_TRUE(r.ok) << r.message;
    r = link.report("back");
  }
  ASSERT_TRUE(r.ok) << r.message;
}

dcm_server_config road_config() {
  dcm_server_config c;
  c.plant = gamble_road(0.72);
  c.initial_supervisor = optimum(c.plant);
  c.supervisor_name = "S*";
  c.adapt = gamble_options();
  return c;
}

std::size_t transition_of(const automaton& g, const std::string& state, const std::string& event) {
  return g.find_transition(*g.find_state(state), *g.events().find(event));
}

TEST(Adaptation, AStateThatIsNotMarkovIsLearnedOnceAndThenOnlyAChangeOfTheWorldRedesigns) {
  // The model's win (0.72) is wrong: the world wins 3 in 10. The design check sees it at
  // risky (and at road, smooth 0.72 observed against 0.45) and the redesign switches to safe,
  // learning road's costs as risky's branch showed them. Under safe the road is smooth 2 in 10
  // (0.18 observed against the learned 0.72): checked against those learned costs it would
  // redesign again, for nothing (the former rule did). The drift test compares it with what
  // safe itself showed, and stays quiet for 3000 missions.
  dcm d(road_config());
  EXPECT_TRUE(enables(d.plant(), optimum(d.plant()), "go_risky"));
  session_link link(d);
  std::mt19937_64 world(11);
  for (std::size_t i = 0; i < 3000; ++i) road_mission(link, i, 0.3, 0.8, 0.2, world);
  link.reset(0);
  adaptation_status s = d.adaptation();
  ASSERT_EQ(s.redesigns.size(), 1u) << "redesigns after the first are false ones";
  for (const moved_state& m : s.redesigns[0].moved) EXPECT_FALSE(m.against_reference);
  EXPECT_EQ(d.generation(), 2u);
  const automaton& g = d.plant();
  const state_id road = *g.find_state("road");
  const std::size_t smooth = transition_of(g, "road", "smooth");
  EXPECT_TRUE(s.learned[road]);
  EXPECT_NEAR(s.costs_in_force[smooth], 0.72, 0.1);  // as risky's branch showed it
  EXPECT_NEAR(s.estimate[smooth], 0.18, 0.06);       // as safe's shows it
  EXPECT_TRUE(s.last_test[road].tested);
  EXPECT_TRUE(s.last_test[road].against_reference);
  EXPECT_FALSE(s.last_test[road].drifted);
  EXPECT_EQ(s.last_test[road].reference_visits, 200u);
  // Against the learned costs, the former rule's test at 200 visits had its threshold at
  // ε + 0.9·sqrt(ln(2kM/δ)/(2·200)) = 0.180: the road's gap is far beyond it.
  const double design_threshold = 0.05 + 0.9 * std::sqrt(std::log(2.0 * 10 * 10 / 0.05) / 400);
  EXPECT_GT(s.costs_in_force[smooth] - s.estimate[smooth], design_threshold + 0.2);

  // Then the road after safe becomes smooth 7 in 10 (Δ = 0.9·0.5 = 0.45 per visit, a visit
  // per mission). With W = r = 200, M = 10 outcomes under safe, k = 10: the threshold is
  // ε + 0.9·sqrt(ln(2kM/δ)·(1/200 + 1/200)/2) = 0.233, crossed after k* = W·0.233/Δ = 104
  // new visits; the next test (every 20) sees it: a delay in (104, 124], ± the noise.
  const double h = 0.9 * std::sqrt(std::log(2.0 * 10 * 10 / 0.05) * (2.0 / 200) / 2.0);
  const double k_star = 200 * (0.05 + h) / 0.45;
  ASSERT_NEAR(k_star, 103.7, 0.5);
  long delay = -1;
  for (std::size_t i = 0; i < 600 && delay < 0; ++i) {
    road_mission(link, 10000 + i, 0.3, 0.8, 0.7, world);
    if (d.adaptation().redesigns.size() > 1) delay = static_cast<long>(i + 1);
  }
  ASSERT_GE(delay, 0) << "the change of the road was not seen within 600 missions";
  std::cout << "[ road ] the change seen " << delay << " missions after it (k* = " << k_star
            << ")\n";
  EXPECT_GE(delay, k_star - 40);
  EXPECT_LE(delay, k_star + 20 + 40);
  s = d.adaptation();
  ASSERT_EQ(s.redesigns.size(), 2u);
  ASSERT_EQ(s.redesigns[1].moved.size(), 1u);
  EXPECT_EQ(s.redesigns[1].moved[0].state, road);
  EXPECT_TRUE(s.redesigns[1].moved[0].against_reference);
}

TEST(Adaptation, AFailedRedesignKeepsTheSupervisorInForceAndSaysWhy) {
  adaptation_options o = gamble_options();
  o.synthesis.max_iterations = 1;  // warm-started, the switch to safe needs a second evaluation
  dcm d(gamble_config(0.72, o));
  session_link link(d);
  std::mt19937_64 world(9);
  for (std::size_t i = 0; i < 300; ++i) gamble_mission(link, i, 0.3, world);
  const adaptation_status s = d.adaptation();
  ASSERT_FALSE(s.redesigns.empty());
  EXPECT_FALSE(s.redesigns.front().ok);
  EXPECT_NE(s.redesigns.front().error.find("did not converge"), std::string::npos)
      << s.redesigns.front().error;
  EXPECT_EQ(d.generation(), 1u);
  EXPECT_EQ(d.supervisor_name(), "S*");
  const nlohmann::ordered_json j = adaptation_to_json(s, d);
  EXPECT_EQ(j["redesigns"][0]["ok"], false);
  EXPECT_TRUE(j["redesigns"][0]["generation"].is_null());
}

TEST(Adaptation, TheRedesignIsTheOptimumForTheLearnedCostsAndAppliesAtTheNextReset) {
  dcm d(gamble_config(0.72, gamble_options()));
  session_link a(d), b(d);
  std::mt19937_64 world(4);
  for (std::size_t i = 0; i < 400; ++i) {
    gamble_mission(a, i, 0.3, world);
    if (!d.adaptation().redesigns.empty()) break;
  }
  ASSERT_EQ(d.generation(), 2u);
  EXPECT_EQ(d.supervisor_name(), "adapted-2");
  EXPECT_EQ(b.session().generation(), 1u);  // b has not reset since
  EXPECT_TRUE(b.session().stats().newer_supervisor_pending);
  b.reset(1);
  EXPECT_EQ(b.session().generation(), 2u);
  const dcm_reply r = b.reset(2);
  EXPECT_EQ(r.enabled, std::vector<std::string>{"go_safe"});
  const adaptation_status s = d.adaptation();
  const redesign_record& rec = s.redesigns.front();
  EXPECT_TRUE(rec.ok);
  ASSERT_EQ(rec.moved.size(), 1u);
  EXPECT_EQ(d.plant().state_name(rec.moved[0].state), "risky");
  EXPECT_GT(rec.mu_initial_after, rec.mu_initial_before);
  // The new supervisor is the optimum of the costs it was designed from.
  automaton learned = d.plant();
  learned.set_costs(s.costs_in_force);
  const synthesis_result cold = synthesize(learned);
  EXPECT_FALSE(enables(learned, cold.policy, "go_risky"));
  EXPECT_NEAR(rec.mu_initial_after, cold.mu[learned.initial()], 1e-9);
}

TEST(Adaptation, TheStatusForAPersonListsTheRedesignsAndTheStates) {
  dcm d(gamble_config(0.72, gamble_options()));
  session_link link(d);
  std::mt19937_64 world(4);
  for (std::size_t i = 0; i < 400 && d.generation() == 1; ++i) gamble_mission(link, i, 0.3, world);
  const nlohmann::json j = nlohmann::json::parse(adaptation_to_json(d.adaptation(), d).dump());
  const std::string text = adaptation_text(j, true);
  EXPECT_EQ(text.rfind("supervisor adapted-2 (generation 2), learning on\n", 0), 0u) << text;
  EXPECT_NE(text.find("\n1 redesign\n"), std::string::npos) << text;
  EXPECT_NE(text.find("risky ("), std::string::npos) << text;   // what moved
  EXPECT_NE(text.find("\nrisky "), std::string::npos) << text;  // its row in the state table
  EXPECT_EQ(adaptation_text(j, false).find("\nrisky "), std::string::npos);
}

TEST(Adaptation, AnAdaptiveDcmRefusesLoadsAndAutomatonSupervisors) {
  dcm d(gamble_config(0.72, gamble_options()));
  EXPECT_EQ(message_of<model_error>([&] { d.set_supervisor(std::nullopt, ""); }),
            "this DCM adapts (--adapt) and designs its own supervisors; restart it to change "
            "them");
  dcm_server_config c = gamble_config(0.72, gamble_options());
  c.initial_supervisor = gamble(0.72);  // an automaton
  EXPECT_NE(message_of<model_error>([&] { dcm bad(std::move(c)); }).find("state-feedback"),
            std::string::npos);
  dcm plain(dcm_server_config{.plant = gamble(0.72)});
  dcm_connection conn(plain);
  const auto j = nlohmann::json::parse(conn.handle(R"({"type":"adaptation"})"));
  EXPECT_EQ(j["code"], "not_adaptive");
}

TEST(Adaptation, RequestsAreAnsweredWhileASlowRedesignRuns) {
  // The redesign sleeps 1.5 s before it synthesises; a second robot's round trips meanwhile
  // must stay far below that.
  std::atomic<bool> running{false};
  adaptation_options o = gamble_options();
  o.synchronous = false;
  o.before_redesign = [&] {
    running = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  };
  dcm_server srv(gamble_config(0.72, o));
  srv.start();
  tcp_link a("127.0.0.1", srv.port()), b("127.0.0.1", srv.port());
  std::mt19937_64 world(3);
  for (std::size_t i = 0; i < 600 && !running; ++i) gamble_mission(a, i, 0.3, world);
  ASSERT_TRUE(running) << "no redesign started";
  std::vector<double> ms;
  std::size_t during = 0;
  while (srv.model().adaptation().redesign_running) {
    const auto t0 = std::chrono::steady_clock::now();
    gamble_mission(b, during, 0.3, world);  // 4 round trips, a reset among them
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    ++during;
  }
  ASSERT_GT(during, 20u);
  std::sort(ms.begin(), ms.end());
  std::cout << "[ slow redesign ] " << during
            << " missions of another robot during it, the slowest " << ms.back() << " ms\n";
  EXPECT_LT(ms.back(), 250.0) << "a mission took " << ms.back() << " ms during the redesign";
  EXPECT_EQ(srv.model().generation(), 2u);
  srv.stop();
}

// ---------------------------------------------------------------------------------------------
// The journal (--state-dir)

adaptation_options journaled(const std::filesystem::path& dir, std::vector<std::string>* log) {
  adaptation_options o = gamble_options();
  o.state_dir = dir;
  if (log) o.log = [log](std::string_view line) { log->emplace_back(line); };
  return o;
}

// Runs `n` missions on a fresh adaptive DCM journaling in `dir`; returns its visits.
std::vector<std::uint64_t> journaled_run(const std::filesystem::path& dir, std::size_t n,
                                         double p_win, std::uint64_t seed) {
  dcm d(gamble_config(0.72, journaled(dir, nullptr)));
  session_link link(d);
  std::mt19937_64 world(seed);
  for (std::size_t i = 0; i < n; ++i) gamble_mission(link, seed * 1000 + i, p_win, world);
  link.reset(0);
  return d.adaptation().visits;
}

TEST(AdaptiveJournal, ARestartReplaysEveryMissionAndRedesign) {
  const auto dir = scratch_dir("state");
  const auto visits = journaled_run(dir, 300, 0.3, 1);  // drifts: one redesign
  std::vector<std::string> log;
  dcm d(gamble_config(0.72, journaled(dir, &log)));
  const adaptation_status s = d.adaptation();
  EXPECT_EQ(s.visits, visits);
  EXPECT_EQ(s.missions, 300u);
  EXPECT_EQ(s.replayed_missions, 300u);
  ASSERT_EQ(s.redesigns.size(), 1u);
  EXPECT_EQ(d.generation(), 2u);  // the redesigned supervisor is in force again
  EXPECT_EQ(d.supervisor_name(), "adapted-2");
  ASSERT_FALSE(log.empty());
  EXPECT_NE(log.back().find("replayed 300 missions"), std::string::npos) << log.back();
}

TEST(AdaptiveJournal, ATornTailIsCutAndTheMissionsBeforeItKept) {
  const auto dir = scratch_dir("state");
  journaled_run(dir, 40, 0.8, 2);
  const auto file = dir / "journal";
  const auto size = std::filesystem::file_size(file);
  std::filesystem::resize_file(file, size - 3);  // the last mission record loses 3 bytes
  std::vector<std::string> log;
  dcm d(gamble_config(0.72, journaled(dir, &log)));
  EXPECT_EQ(d.adaptation().missions, 39u);
  ASSERT_FALSE(log.empty());
  EXPECT_NE(log.front().find("is torn"), std::string::npos) << log.front();
  // The record starts at size − (length, crc, type, generation, count, 4 bytes per outcome).
  const std::size_t record = 4 + 4 + 1 + 8 + 4 + 3 * 4;  // a mission of the gamble: 3 outcomes
  EXPECT_NE(log.front().find("at byte " + std::to_string(size - record)), std::string::npos)
      << log.front();
}

TEST(AdaptiveJournal, ABitFlipCutsTheJournalAtTheCorruptRecord) {
  const auto dir = scratch_dir("state");
  journaled_run(dir, 40, 0.8, 3);
  const auto file = dir / "journal";
  const auto size = std::filesystem::file_size(file);
  const std::size_t record = 4 + 4 + 1 + 8 + 4 + 3 * 4;
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    // Inside the payload of the 30th mission record from the end: 29 more follow it.
    f.seekp(static_cast<std::streamoff>(size - 30 * record + 12));
    char c = 0;
    f.read(&c, 1);
    f.seekp(static_cast<std::streamoff>(size - 30 * record + 12));
    c = static_cast<char>(c ^ 0x10);
    f.write(&c, 1);
  }
  std::vector<std::string> log;
  dcm d(gamble_config(0.72, journaled(dir, &log)));
  EXPECT_EQ(d.adaptation().missions, 10u);
  ASSERT_FALSE(log.empty());
  EXPECT_NE(log.front().find("corrupt"), std::string::npos) << log.front();
  EXPECT_NE(log.front().find("at byte " + std::to_string(size - 30 * record)), std::string::npos)
      << log.front();
  EXPECT_EQ(std::filesystem::file_size(file), size - 30 * record);
}

TEST(AdaptiveJournal, AJournalOfAnotherModelIsRefusedNamingTheMismatch) {
  const auto dir = scratch_dir("state");
  journaled_run(dir, 5, 0.8, 4);
  dcm_server_config c = gamble_config(0.72, journaled(dir, nullptr));
  std::vector<std::string> names;
  for (state_id q = 0; q < c.plant.num_states(); ++q) names.push_back(c.plant.state_name(q));
  names[*c.plant.find_state("fine")] = "calm_end";
  c.plant.set_state_names(names);
  c.initial_supervisor = optimum(c.plant);
  const std::string m = message_of<journal_error>([&] { dcm d(std::move(c)); });
  EXPECT_NE(m.find("was written for another model"), std::string::npos) << m;
  EXPECT_NE(m.find("'fine' in the journal, 'calm_end' here"), std::string::npos) << m;
}

TEST(AdaptiveJournal, ASecondDcmOnTheSameDirectoryIsRefused) {
  const auto dir = scratch_dir("state");
  dcm first(gamble_config(0.72, journaled(dir, nullptr)));
  const std::string m =
      message_of<journal_error>([&] { dcm second(gamble_config(0.72, journaled(dir, nullptr))); });
  EXPECT_NE(m.find("is in use by another musel serve (pid " + std::to_string(getpid())),
            std::string::npos)
      << m;
}

TEST(AdaptiveJournal, AFullDiskPausesLearningAndTheRobotsAreStillServed) {
  // In a child process: the file-size limit stands in for a full disk (EFBIG, as ENOSPC).
  const auto dir = scratch_dir("state");
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    signal(SIGXFSZ, SIG_IGN);
    int code = 0;
    try {
      dcm d(gamble_config(0.72, journaled(dir, nullptr)));
      const auto start = std::filesystem::file_size(dir / "journal");
      rlimit limit{};
      getrlimit(RLIMIT_FSIZE, &limit);
      limit.rlim_cur = start + 10 * (4 + 4 + 1 + 8 + 4 + 12);  // room for 10 missions
      setrlimit(RLIMIT_FSIZE, &limit);
      session_link link(d);
      std::mt19937_64 world(5);
      for (std::size_t i = 0; i < 30; ++i) gamble_mission(link, i, 0.8, world);
      const dcm_reply r = link.reset(99);  // still answered
      const adaptation_status s = d.adaptation();
      if (!r.ok)
        code = 10;
      else if (s.missions != 10)
        code = 11;
      else if (s.missions_not_journaled != 20)
        code = 12;
      else if (s.paused.find("File too large") == std::string::npos)
        code = 13;
      else if (std::filesystem::file_size(dir / "journal") != limit.rlim_cur)
        code = 14;
    } catch (...) {
      code = 20;
    }
    _exit(code);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status)) << "the child died of signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 0)
      << "10: no reply, 11: counted missions, 12: not journaled, 13: reason, 14: file size";
}

// ---------------------------------------------------------------------------------------------
// kill -9: musel serve --adapt --state-dir killed at 20 random moments during robot sessions

// A robot that walks the robot plant: the DCM's decision where it gives one, else a random
// uncontrollable event of the state, at most 40 events a mission. It counts the visits it
// reported (each report the DCM accepted is one visit of the state it left).
struct walker {
  const automaton& g;
  std::mt19937_64 rng;
  std::vector<std::uint64_t> pending;  // the mission in progress

  // The next report, or nothing when the robot has nothing to report at this state.
  std::optional<dcm_reply> step(tcp_link& link, const dcm_reply& at) {
    std::string event;
    if (at.decision) {
      event = *at.decision;
    } else {
      std::vector<std::string> choices;
      for (const transition& t : g.out(static_cast<state_id>(at.plant_state)))
        if (!g.events().controllable(t.event)) choices.push_back(g.events().name(t.event));
      if (choices.empty()) return std::nullopt;
      event = choices[std::uniform_int_distribution<std::size_t>(0, choices.size() - 1)(rng)];
    }
    const std::size_t from = at.plant_state;
    dcm_reply r = link.report(event);
    if (r.ok) ++pending[from];
    return r;
  }
};

TEST(AdaptiveJournalCli, EveryAcknowledgedMissionSurvivesKillNineExactlyOnce) {
  const std::filesystem::path musel = musel_binary();
  if (!std::filesystem::exists(musel)) GTEST_SKIP() << "no musel binary at " << musel;
  const auto dir = scratch_dir("state");
  const automaton g = costed_robot_plant();
  auto start = [&] {
    served s =
        spawn_serve(musel, {"--model", robot_file("plant.yaml"), "--costs", robot_file("costs.csv"),
                            "--adapt", "--state-dir", dir.string(), "--forget", "100",
                            "--min-visits", "50", "--port", "0", "--json", "--quiet"});
    const auto j = nlohmann::json::parse(s.first_line, nullptr, false);
    if (j.is_discarded() || !j.contains("port"))
      throw std::runtime_error("musel serve did not start: " + s.first_line);
    return std::pair{s.pid, j["port"].get<std::uint16_t>()};
  };
  tcp_link_options quick;
  quick.connect_timeout = quick.timeout = std::chrono::milliseconds(5000);

  std::vector<std::uint64_t> acked(g.num_states(), 0);
  std::uint64_t acked_missions = 0, missions_in_doubt = 0;
  walker robot{g, std::mt19937_64(11), std::vector<std::uint64_t>(g.num_states(), 0)};
  std::mt19937_64 moments(12);
  auto [pid, port] = start();
  for (int kill = 0; kill <= 20; ++kill) {
    // Sessions of 1 to 8 missions until the server dies (or, after the 20th kill, 300 more).
    std::atomic<bool> killed{false};
    std::thread killer;
    if (kill < 20)
      killer = std::thread(
          [&, victim = pid, wait = std::uniform_int_distribution<int>(30, 400)(moments)] {
            std::this_thread::sleep_for(std::chrono::milliseconds(wait));
            ::kill(victim, SIGKILL);
            killed = true;
          });
    std::vector<std::uint64_t> in_doubt;  // a mission whose ending reset got no answer
    std::uint64_t done = 0;
    try {
      while (kill < 20 || done < 300) {
        tcp_link link("127.0.0.1", port, quick);
        const int missions = std::uniform_int_distribution<int>(1, 8)(robot.rng);
        for (int m = 0; m < missions; ++m) {
          in_doubt = robot.pending;
          dcm_reply r = link.reset(robot.rng());
          in_doubt.clear();
          for (std::size_t k = 0; k < g.num_states(); ++k) acked[k] += robot.pending[k];
          if (std::any_of(robot.pending.begin(), robot.pending.end(), [](auto n) { return n; }))
            ++acked_missions;
          std::fill(robot.pending.begin(), robot.pending.end(), 0);
          ++done;
          for (int e = 0; e < 40; ++e) {
            const std::optional<dcm_reply> next = robot.step(link, r);
            if (!next) break;
            r = *next;
          }
        }
        in_doubt = robot.pending;
        link.reset(0);  // ends the last mission: acknowledged
        in_doubt.clear();
        for (std::size_t k = 0; k < g.num_states(); ++k) acked[k] += robot.pending[k];
        if (std::any_of(robot.pending.begin(), robot.pending.end(), [](auto n) { return n; }))
          ++acked_missions;
        std::fill(robot.pending.begin(), robot.pending.end(), 0);
        link.close();
      }
    } catch (const dcm_unavailable&) {
      ASSERT_TRUE(kill < 20) << "the DCM went away without being killed";
    }
    if (killer.joinable()) killer.join();
    ASSERT_EQ(killed.load(), kill < 20);
    if (kill == 20) break;
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    std::fill(robot.pending.begin(), robot.pending.end(), 0);  // never acknowledged: lost
    std::tie(pid, port) = start();
    // The restarted server has every acknowledged mission, and the one in doubt or not.
    tcp_link link("127.0.0.1", port, quick);
    const nlohmann::json a = link.adaptation(false);
    link.close();
    const auto missions = a["missions"].get<std::uint64_t>();
    const bool doubt = std::any_of(in_doubt.begin(), in_doubt.end(), [](auto n) { return n; });
    ASSERT_TRUE(missions == acked_missions || (doubt && missions == acked_missions + 1))
        << "kill " << kill << ": the journal has " << missions << " missions, " << acked_missions
        << " were acknowledged" << (doubt ? " and one was in doubt" : "");
    if (missions == acked_missions + 1) {
      for (std::size_t k = 0; k < g.num_states(); ++k) acked[k] += in_doubt[k];
      ++acked_missions;
      ++missions_in_doubt;
    }
    ASSERT_EQ(a["visits"].get<std::vector<std::uint64_t>>(), acked) << "after kill " << kill;
  }
  tcp_link link("127.0.0.1", port, quick);
  const nlohmann::json a = link.adaptation(false);
  link.close();
  // What a person sees: musel adapt-status against the same server.
  std::string status;
  {
    const std::string command = musel.string() + " adapt-status 127.0.0.1:" + std::to_string(port);
    FILE* out = ::popen(command.c_str(), "r");
    ASSERT_NE(out, nullptr);
    char buffer[4096];
    while (std::size_t n = std::fread(buffer, 1, sizeof buffer, out)) status.append(buffer, n);
    EXPECT_EQ(::pclose(out), 0);
  }
  EXPECT_NE(status.find(fmt::format("missions {}, events", acked_missions)), std::string::npos)
      << status;
  EXPECT_NE(status.find("journal " + (dir / "journal").string()), std::string::npos) << status;
  ::kill(pid, SIGTERM);
  await_exit(pid, 10);
  EXPECT_EQ(a["missions"].get<std::uint64_t>(), acked_missions);
  EXPECT_EQ(a["visits"].get<std::vector<std::uint64_t>>(), acked);
  EXPECT_GT(acked_missions, 300u);
  std::cout << "[ kill -9 ] 20 kills, " << acked_missions << " missions counted exactly once ("
            << missions_in_doubt << " whose reset was cut off were journaled before the kill)\n";
}

}  // namespace
