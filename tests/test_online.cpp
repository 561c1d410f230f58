// The running estimate with a sliding window and the (ε, δ) drift test (identify/online.hpp,
// docs/adaptation.md): without forgetting it is identify() to the bit; a window forgets
// exactly what left it; the test keeps its false-alarm rate below δ and sees a real change
// within the delay the window predicts.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "musel/error.hpp"
#include "musel/identify/identify.hpp"
#include "musel/identify/online.hpp"
#include "musel/identify/traces.hpp"
#include "support/models.hpp"

namespace {

using namespace musel;
using namespace musel::fixtures;

// A state with two self-loops a and b (and nothing else): the smallest plant whose costs can
// drift.
automaton two_loops() {
  auto events = std::make_shared<event_table>();
  const event_id a = events->add("a", false), b = events->add("b", false);
  automaton_builder builder(events, "two-loops");
  const state_id q = builder.add_state("q", 1.0);
  builder.set_initial(q);
  builder.add_transition(q, a, q, 0.3);
  builder.add_transition(q, b, q, 0.6);
  return std::move(builder).build();
}

std::vector<double> costs_of(const automaton& g) {
  return {g.costs().begin(), g.costs().end()};
}

// Feeds `n` events of the two-loop plant, a with probability p_a, from rng.
void feed(online_estimator& e, std::mt19937_64& rng, double p_a, std::size_t n) {
  std::bernoulli_distribution is_a(p_a);
  for (std::size_t i = 0; i < n; ++i) e.observe_transition(is_a(rng) ? 0 : 1);
}

TEST(OnlineEstimator, WithoutForgettingItIsIdentifyToTheBit) {
  const automaton g = costed_robot_plant();
  const auto traces = sample_walks(g, 400, 17);
  identify_options o;
  o.restart_each_line = true;
  const identification id = identify(g, traces, o);

  online_estimator e(g, o.theta);
  for (const mission_trace& m : traces) {
    state_id q = g.initial();
    for (const std::string& name : m.events) {
      const auto ev = g.events().find(name);
      const std::size_t t = ev ? g.find_transition(q, *ev) : automaton::npos;
      if (t == automaton::npos) {
        e.observe_other(q);
        continue;
      }
      e.observe_transition(t);
      q = g.transitions()[t].target;
    }
    e.observe_other(q);  // the walk's end is an exit from the model
  }
  EXPECT_EQ(e.costs(o.fallback), costs_of(id.plant));
  for (state_id q = 0; q < g.num_states(); ++q) EXPECT_EQ(e.visits(q), id.visits[q]);
}

TEST(OnlineEstimator, AWindowForgetsExactlyWhatLeftIt) {
  const automaton g = two_loops();
  const double theta = 0.1;
  online_estimator e(g, theta, 8);
  for (int i = 0; i < 50; ++i) e.observe_transition(0);  // an old environment: only a
  EXPECT_DOUBLE_EQ(e.estimate(0), 1.0 - theta);
  // The last 8 visits: a b b b, a b b (other): 2 a, 5 b, one unmodelled event.
  for (int k : {0, 1, 1, 1, 0, 1, 1}) e.observe_transition(static_cast<std::size_t>(k));
  e.observe_other(0);
  EXPECT_EQ(e.visits(0), 58u);
  EXPECT_EQ(e.recent_visits(0), 8u);
  EXPECT_DOUBLE_EQ(e.estimate(0), (1.0 - theta) * 2.0 / 8.0);
  EXPECT_DOUBLE_EQ(e.estimate(1), (1.0 - theta) * 5.0 / 8.0);
  EXPECT_EQ(e.costs(unvisited_fallback::uniform),
            (std::vector<double>{(1.0 - theta) * 2.0 / 8.0, (1.0 - theta) * 5.0 / 8.0}));
}

TEST(DriftTest, AStationaryPlantRarelyTriggersARedesign) {
  // 2000 tests, each on a window of 400 fresh visits (disjoint windows: independent tests), the
  // costs in force the true ones. Each test is false with probability at most δ = 0.05, so the
  // count is at most Binomial(2000, 0.05): mean 100, sd 9.7; the test allows 100 + 4 sd. With
  // Hoeffding's slack the seeded count is far lower (checked below too, as a sanity bound).
  const automaton g = two_loops();
  const double theta = 0.1;
  const std::vector<double> truth = {(1 - theta) * 0.3, (1 - theta) * 0.7};
  std::mt19937_64 rng(2004);
  online_estimator e(g, theta, 400);
  drift_options o;
  o.epsilon = 0.0;
  o.delta = 0.05;
  o.min_visits = 400;
  std::size_t false_alarms = 0;
  for (int k = 0; k < 2000; ++k) {
    feed(e, rng, 0.3, 400);
    const drift_report r = test_drift(e, truth, o);
    ASSERT_EQ(r.tested, 1u);
    false_alarms += r.redesign;
  }
  EXPECT_LE(false_alarms, 139u);
  EXPECT_LE(false_alarms, 20u) << "Hoeffding's bound is loose: far fewer than δ expected";
}

TEST(DriftTest, ARealChangeIsSeenWithinTheDelayTheWindowPredicts) {
  // In force: P(a) = 0.3. From now on P(a) = 0.5: the costs move by Δ = 0.2 (1 − θ). After k of
  // W new visits the windowed estimate is expected at 0.3 + (k/W)·0.2 (times 1 − θ), so it
  // crosses the threshold ε + h (h the Hoeffding half-width) near k* = W (ε + h)/Δ.
  const automaton g = two_loops();
  const double theta = 0.1;
  const std::size_t window = 400;
  const std::vector<double> in_force = {(1 - theta) * 0.3, (1 - theta) * 0.7};
  drift_options o;
  o.epsilon = 0.05;
  o.delta = 0.05;
  o.min_visits = window;
  const double h = (1 - theta) * std::sqrt(std::log(2.0 * 2 / o.delta) / (2.0 * window));
  const double delta_cost = (1 - theta) * 0.2;
  const double predicted = window * (o.epsilon + h) / delta_cost;
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    std::mt19937_64 rng(seed);
    online_estimator e(g, theta, window);
    feed(e, rng, 0.3, window);
    ASSERT_FALSE(test_drift(e, in_force, o).redesign) << "seed " << seed;
    std::size_t delay = 0;
    while (!test_drift(e, in_force, o).redesign && delay < 2 * window) {
      feed(e, rng, 0.5, 1);
      ++delay;
    }
    // Seeded noise of a few standard deviations of the window's mean (sd ≈ 0.024·W/Δ ≈ 50).
    EXPECT_GT(static_cast<double>(delay), predicted - 150) << "seed " << seed;
    EXPECT_LT(static_cast<double>(delay), predicted + 150) << "seed " << seed;
    const drift_report r = test_drift(e, in_force, o);
    EXPECT_NEAR(r.states[0].threshold, o.epsilon + h, 1e-12);
    EXPECT_GT(r.states[0].statistic, r.states[0].threshold);
  }
}

TEST(DriftTest, StatesWithTooFewVisitsAreReportedNotTested) {
  const automaton g = costed_robot_plant();
  online_estimator e(g, 0.01, 100);
  e.observe_transition(g.offsets()[g.initial()]);
  drift_options o;
  o.min_visits = 2;
  const drift_report r = test_drift(e, costs_of(g), o);
  EXPECT_EQ(r.tested, 0u);
  EXPECT_FALSE(r.redesign);
  std::size_t with_events = 0;
  for (state_id q = 0; q < g.num_states(); ++q) with_events += !g.out(q).empty();
  EXPECT_EQ(r.states.size(), with_events);
  for (const state_drift& d : r.states) EXPECT_FALSE(d.tested);
}

TEST(DriftTest, BadOptionsAreModelErrors) {
  const automaton g = two_loops();
  online_estimator e(g, 0.1, 10);
  const std::vector<double> costs = {0.3, 0.6};
  EXPECT_THROW(test_drift(e, costs, {.epsilon = -0.1}), model_error);
  EXPECT_THROW(test_drift(e, costs, {.delta = 0.0}), model_error);
  EXPECT_THROW(test_drift(e, costs, {.delta = 1.0}), model_error);
  EXPECT_THROW(test_drift(e, std::vector<double>{0.3}, {}), model_error);
  EXPECT_THROW(online_estimator(g, 1.0), model_error);
}

// q: two commands c1, c2 and an outcome u, 0.3 each (θ = 0.1), all back to q; the supervisor
// disables c2. T(q) = 0.9, E(q) = 0.6: the enabled events show 1.5 times their plant costs.
automaton one_choice() {
  auto events = std::make_shared<event_table>();
  const event_id c1 = events->add("c1", true), c2 = events->add("c2", true);
  const event_id u = events->add("u", false);
  automaton_builder builder(events, "one-choice");
  const state_id q = builder.add_state("q", 1.0);
  builder.set_initial(q);
  builder.add_transition(q, c1, q, 0.3);
  builder.add_transition(q, c2, q, 0.3);
  builder.add_transition(q, u, q, 0.3);
  return std::move(builder).build();
}

TEST(DriftBaseline, ASupervisorScalesTheEnabledEventsAndPoolsTheCommands) {
  const automaton g = one_choice();
  const state_feedback f{{1, 0, 1}};
  const drift_baseline b = make_baseline(g, &f);
  EXPECT_DOUBLE_EQ(b.scale[0], 1.5);
  EXPECT_DOUBLE_EQ(b.expected[0], 0.45);
  EXPECT_EQ(b.expected[1], 0.0);
  EXPECT_DOUBLE_EQ(b.expected[2], 0.45);
  EXPECT_EQ(b.disabled, (std::vector<unsigned char>{0, 1, 0}));
  EXPECT_EQ(b.pooled, (std::vector<unsigned char>{1, 1, 0}));
  EXPECT_EQ(b.outcomes[0], 2u);  // the command pool and u
  EXPECT_EQ(b.total_outcomes, 2u);
  // The open plant: nothing scaled, both commands in the pool.
  const drift_baseline open = make_baseline(g, nullptr);
  EXPECT_EQ(open.expected, costs_of(g));
  EXPECT_EQ(open.outcomes[0], 2u);
}

TEST(DriftBaseline, LearnedCostsUndoTheScaleAndKeepWhatCannotBeSeen) {
  const automaton g = one_choice();
  const state_feedback f{{1, 0, 1}};
  const drift_baseline b = make_baseline(g, &f);
  const std::vector<double> in_force = costs_of(g);
  drift_options o{.epsilon = 0.02, .delta = 0.05, .min_visits = 100, .tests_per_window = 10};
  // As in force: half the visits start c1, half see u. Nothing moves.
  online_estimator same(g, 0.1, 1000);
  for (int i = 0; i < 500; ++i) {
    same.observe_transition(0);
    same.observe_transition(2);
  }
  const auto kept = adapted_costs(same, b, in_force, 100);
  EXPECT_NEAR(kept[0], 0.3, 1e-15);
  EXPECT_EQ(kept[1], 0.3);  // disabled: its cost in force
  EXPECT_NEAR(kept[2], 0.3, 1e-15);
  EXPECT_NEAR(test_state_drift(same, b, 0, o).drift.statistic, 0.0, 1e-15);
  // u now ends 60 % of the visits: u 0.54 and the pool 0.36 as observed, 0.36 and 0.24 in
  // plant costs (÷ 1.5). Both outcomes moved by 0.09.
  online_estimator moved(g, 0.1, 1000);
  for (int i = 0; i < 400; ++i) moved.observe_transition(0);
  for (int i = 0; i < 600; ++i) moved.observe_transition(2);
  const auto learned = adapted_costs(moved, b, in_force, 100);
  EXPECT_NEAR(learned[0], 0.24, 1e-15);
  EXPECT_EQ(learned[1], 0.3);
  EXPECT_NEAR(learned[2], 0.36, 1e-15);
  const state_test t = test_state_drift(moved, b, 0, o);
  EXPECT_TRUE(t.drift.tested);
  EXPECT_NEAR(t.drift.statistic, 0.09, 1e-15);
  // h = 0.9·sqrt(ln(2·10·2/0.05)/(2·1000)) = 0.0523; the threshold ε + h = 0.0723 < 0.09.
  EXPECT_NEAR(t.drift.threshold, 0.02 + 0.9 * std::sqrt(std::log(800.0) / 2000.0), 1e-15);
  EXPECT_TRUE(t.drift.drifted);
  EXPECT_DOUBLE_EQ(t.alpha, 0.05 * 2 / (10 * 2));
  // Too few visits: not tested, nothing learned.
  online_estimator few(g, 0.1, 1000);
  for (int i = 0; i < 99; ++i) few.observe_transition(2);
  EXPECT_FALSE(test_state_drift(few, b, 0, o).drift.tested);
  EXPECT_EQ(test_state_drift(few, b, 0, o).alpha, 0.0);
  EXPECT_EQ(adapted_costs(few, b, in_force, 100), in_force);
}

}  // namespace

namespace {

TEST(ReferenceTest, TwoSamplesOfTheSameClosedLoopAreComparedWithBothHalfWidths) {
  // one_choice under f = {c1, u}: the reference sees c1 in 300 of 500 visits (the pool 0.54
  // with θ = 0.1, u 0.36); the window of 400 sees c1 in 200 (pool 0.45, u 0.45). The two
  // outcomes moved by 0.09 each: the statistic.
  const automaton g = one_choice();
  const state_feedback f{{1, 0, 1}};
  const drift_baseline b = make_baseline(g, &f);
  drift_options o{.epsilon = 0.02, .delta = 0.05, .min_visits = 400, .tests_per_window = 10};
  reference_sample ref(g, 0.1, 500);
  online_estimator est(g, 0.1, 400);
  for (int i = 0; i < 500; ++i) ref.observe_transition(0, i < 300 ? 0 : 2);
  ref.observe_transition(0, 0);  // complete: no longer taken
  EXPECT_TRUE(ref.complete(0));
  EXPECT_EQ(ref.visits(0), 500u);
  EXPECT_NEAR(ref.frequency(0), 0.54, 1e-15);
  EXPECT_NEAR(ref.frequency(2), 0.36, 1e-15);
  for (int i = 0; i < 400; ++i) est.observe_transition(i < 200 ? 0 : 2);
  const state_test t = test_state_against_reference(est, ref, b, 0, o);
  EXPECT_TRUE(t.drift.tested);
  EXPECT_TRUE(t.drift.against_reference);
  EXPECT_EQ(t.drift.reference_visits, 500u);
  EXPECT_NEAR(t.drift.statistic, 0.09, 1e-15);
  // h = 0.9·sqrt(ln(2·10·2/0.05)·(1/400 + 1/500)/2) = 0.1104: wider than one sample of 400
  // against exact costs (0.0823), so 0.09 < 0.02 + 0.1104 is not a drift here.
  const double h = 0.9 * std::sqrt(std::log(800.0) * (1.0 / 400 + 1.0 / 500) / 2.0);
  EXPECT_NEAR(h, 0.1104, 5e-5);
  EXPECT_NEAR(t.drift.threshold, 0.02 + h, 1e-15);
  EXPECT_FALSE(t.drift.drifted);
  EXPECT_DOUBLE_EQ(t.alpha, 0.05 * 2 / (10 * 2));
  // u at 3 visits in 4 of the window: moved by 0.315, a drift.
  online_estimator far(g, 0.1, 400);
  for (int i = 0; i < 400; ++i) far.observe_transition(i < 100 ? 0 : 2);
  EXPECT_TRUE(test_state_against_reference(far, ref, b, 0, o).drift.drifted);
  // A reference not yet complete: not tested, nothing spent.
  ref.restart(0);
  EXPECT_EQ(ref.visits(0), 0u);
  const state_test none = test_state_against_reference(est, ref, b, 0, o);
  EXPECT_FALSE(none.drift.tested);
  EXPECT_EQ(none.alpha, 0.0);
}

TEST(ReferenceTest, BadArgumentsAreModelErrors) {
  const automaton g = one_choice();
  EXPECT_THROW(reference_sample(g, 1.0, 10), model_error);
  EXPECT_THROW(reference_sample(g, 0.1, 0), model_error);
}

}  // namespace
