// The adaptation experiment (robot/experiment/adaptation.hpp, docs/adaptation.md, "The
// experiment") in miniature, and the DCM in the simulator's loop through dcm_policy.
#include <gtest/gtest.h>

#include <algorithm>

#include "musel/dcm/dcm_policy.hpp"
#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/robot/experiment/adaptation.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "musel/synth/synthesize.hpp"
#include "support/models.hpp"

namespace {

using namespace musel;
using namespace musel::fixtures;

// Checks every decision of a dcm_policy against the supervisor it serves: the DCM's plant
// state is the simulator's model state, and the decision is one the state feedback allows
// among the offered commands (what feedback_policy would choose from).
class checking_policy final : public decision_policy {
 public:
  checking_policy(dcm_policy& inner, session_link& link, const automaton& plant,
                  const state_feedback& f)
      : inner_(inner), link_(link), plant_(plant), f_(f) {}
  std::string name() const override { return inner_.name(); }
  void start_mission(std::size_t m) override { inner_.start_mission(m); }
  void observe(const observed_step& s) override { inner_.observe(s); }
  std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) override {
    ++decisions;
    EXPECT_EQ(link_.session().plant_state(), d.plant_state);
    std::vector<event_id> allowed;
    for (event_id e : d.offered) {
      const std::size_t t = plant_.find_transition(d.plant_state, e);
      if (t != automaton::npos && f_.enabled[t]) allowed.push_back(e);
    }
    const std::optional<event_id> c = inner_.choose(d, rng);
    if (c) {
      EXPECT_NE(std::find(allowed.begin(), allowed.end(), *c), allowed.end());
    } else {
      EXPECT_TRUE(allowed.empty());
      ++waits;
    }
    return c;
  }
  std::size_t decisions = 0, waits = 0;

 private:
  dcm_policy& inner_;
  session_link& link_;
  const automaton& plant_;
  const state_feedback& f_;
};

TEST(DcmPolicy, DecidesAsTheSupervisorAllowsAndTracksTheSimulatorsState) {
  const automaton costed = costed_robot_plant();
  const synthesis_result s = synthesize(costed);
  const simulator sim(read_scenario(robot_file("scenario.yaml")), robot_plant());
  dcm_server_config c;
  c.plant = costed;
  c.initial_supervisor = supervisor(s.policy);
  c.decide = decide_mode::uniform;
  dcm d(std::move(c));
  session_link link(d);
  dcm_policy p(link, sim.events(), "dcm", 11);
  checking_policy check(p, link, costed, s.policy);
  const run_result r = sim.run(check, {.missions = 300, .seed = 5});
  EXPECT_EQ(p.refused(), 0u) << p.last_refusal();
  EXPECT_GT(check.decisions, 1000u);
  EXPECT_EQ(r.policy, "dcm");

  // Against feedback_policy over the same missions: the same supervisor, so the same closed
  // loop; the decisions come from another stream (the DCM's, seeded by the mission), so the
  // runs differ in detail but not much in what they earn.
  feedback_policy f(costed, s.policy, "S*");
  const run_result rf = sim.run(f, {.missions = 300, .seed = 5});
  const double a = summarize(sim, r).cumulative_performance();
  const double b = summarize(sim, rf).cumulative_performance();
  EXPECT_NEAR(a, b, 0.15 * std::abs(b));

  // The same seed, the same missions: mission i resets the DCM from (seed, i).
  dcm_server_config c2;
  c2.plant = costed;
  c2.initial_supervisor = supervisor(s.policy);
  c2.decide = decide_mode::uniform;
  dcm d2(std::move(c2));
  session_link link2(d2);
  dcm_policy p2(link2, sim.events(), "dcm", 11);
  const run_result r2 = sim.run(p2, {.missions = 300, .seed = 5});
  ASSERT_EQ(r2.missions.size(), r.missions.size());
  for (std::size_t i = 0; i < r.missions.size(); ++i)
    EXPECT_EQ(r2.missions[i].events, r.missions[i].events) << i;
}

TEST(DcmPolicy, TheOpenPlantDecidesAmongEveryOfferedCommand) {
  const simulator sim(read_scenario(robot_file("scenario.yaml")), robot_plant());
  dcm_server_config c;
  c.plant = robot_plant();
  c.decide = decide_mode::uniform;  // no costs needed
  dcm d(std::move(c));
  session_link link(d);
  dcm_policy p(link, sim.events(), "G", 3);
  const run_result r = sim.run(p, {.missions = 100, .seed = 9});
  EXPECT_EQ(p.refused(), 0u) << p.last_refusal();
  std::size_t waits = 0;
  for (const auto& m : r.missions) waits += m.waits;
  EXPECT_EQ(waits, 0u);  // the open plant enables every command the robot offers
  EXPECT_EQ(d.stats().counts.resets, 100u);
}

// The shipped drift scenario with its change moved to mission 300, and a small run.
adaptation_experiment_options small_options() {
  adaptation_experiment_options o;
  o.identify_missions = 600;
  o.missions = 300 + 900;
  o.stationary_missions = 1500;
  o.seed = 2004;
  return o;
}

scenario small_world() {
  scenario w = read_scenario(robot_file("scenario-drift.yaml"));
  w.change->after_mission = 300;
  return w;
}

TEST(AdaptationExperiment, InMiniatureTheAdaptiveDcmBeatsTheFixedSupervisorAfterTheChange) {
  const adaptation_experiment_result r =
      run_adaptation_experiment(small_world(), robot_plant(), small_options());
  ASSERT_EQ(r.contenders.size(), 4u);
  EXPECT_EQ(r.contenders[0].key, "fixed");
  EXPECT_EQ(r.contenders[1].key, "adaptive");
  EXPECT_EQ(r.contenders[2].key, "oracle");
  EXPECT_EQ(r.contenders[3].key, "null");
  const double fixed = r.contender("fixed").cumulative_after_change;
  const double adaptive = r.contender("adaptive").cumulative_after_change;
  const double oracle = r.contender("oracle").cumulative_after_change;
  const double null = r.contender("null").cumulative_after_change;
  std::printf(
      "after the change: fixed %.1f, adaptive %.1f, oracle %.1f, null %.1f; delay %s; "
      "%zu swaps; stationary %zu false redesigns, budget %.3f\n",
      fixed, adaptive, oracle, null,
      r.detection_delay ? std::to_string(*r.detection_delay).c_str() : "none", r.swaps.size(),
      r.false_redesigns.size(), r.stationary_alpha_spent);
  EXPECT_GT(adaptive, fixed);
  EXPECT_GE(oracle, fixed);
  EXPECT_GT(fixed, null);  // the old optimum is wrong after the change, not useless
  // The old optimum fights, which the change makes a losing bet: it is worse by μ too.
  EXPECT_LT(r.fixed_mu_after, r.oracle_mu_after);
  ASSERT_TRUE(r.detection_delay.has_value());
  EXPECT_GT(*r.detection_delay, 0u);
  EXPECT_LT(*r.detection_delay, r.missions - r.change_at);
  EXPECT_EQ(r.redesigns_before_change, 0u);
  // Before the change every contender but the open plant runs the same supervisor on the same
  // missions; fixed and oracle do so with the same decision stream, mission for mission.
  for (std::size_t i = 0; i < r.change_at; ++i)
    ASSERT_EQ(r.contender("fixed").performance[i], r.contender("oracle").performance[i]) << i;
  // The stationary run: its false redesigns within the α its tests spent.
  EXPECT_EQ(r.stationary_missions, 1500u);
  EXPECT_GT(r.stationary_tests, 0u);
  EXPECT_GT(r.stationary_alpha_spent, 0.0);
  EXPECT_LE(static_cast<double>(r.false_redesigns.size()), r.stationary_alpha_spent);
  // The CSV: a header and one line per mission.
  const std::string csv = adaptation_csv(r);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "mission,fixed,adaptive,oracle,null");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), static_cast<long>(r.missions + 1));
}

TEST(AdaptationExperiment, TheResultsDoNotDependOnTheThreads) {
  adaptation_experiment_options o = small_options();
  o.missions = 300 + 400;
  o.stationary_missions = 300;
  o.threads = 1;
  const adaptation_experiment_result a = run_adaptation_experiment(small_world(), robot_plant(), o);
  o.threads = 2;
  const adaptation_experiment_result b = run_adaptation_experiment(small_world(), robot_plant(), o);
  for (std::size_t k = 0; k < a.contenders.size(); ++k)
    EXPECT_EQ(a.contenders[k].cumulative, b.contenders[k].cumulative) << a.contenders[k].key;
  ASSERT_EQ(a.swaps.size(), b.swaps.size());
  for (std::size_t i = 0; i < a.swaps.size(); ++i)
    EXPECT_EQ(a.swaps[i].mission, b.swaps[i].mission);
  EXPECT_EQ(a.false_redesigns, b.false_redesigns);
  EXPECT_EQ(a.stationary_alpha_spent, b.stationary_alpha_spent);
}

TEST(AdaptationExperiment, BadInputsAreReported) {
  scenario w = read_scenario(robot_file("scenario.yaml"));
  EXPECT_THROW(run_adaptation_experiment(w, robot_plant(), small_options()), model_error);
  adaptation_experiment_options o = small_options();
  o.missions = 300;  // the change is at mission 300: nothing after it
  EXPECT_THROW(run_adaptation_experiment(small_world(), robot_plant(), o), model_error);
}

}  // namespace
