// Q-learning (docs/learning.md): exact convergence on a small chain, the learner in the robot
// simulator, determinism, option checks.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/model_file.hpp"
#include "musel/learn/qlearning.hpp"
#include "musel/measure/measure.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/synth/synthesize.hpp"

#include "support/models.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

// q0 --a!(0.45)--> q1 (χ 0.3) --u(0.6)--> q0, --w(0.3)--> q4 (χ −0.5) --x(0.9)--> q0
// q0 --b!(0.45)--> q2 --c!(0.45)--> q3 (χ 1) --v(0.9)--> q0
//                  q2 --d!(0.45)--> q0
// a pays at once, b then c pays later: the optimum is {b at q0, c at q2}, μ(q0) = 810/271.
struct trap {
  automaton g;
  std::size_t a, b, c, d;  // transition indices
};

trap make_trap() {
  auto events = std::make_shared<event_table>();
  const event_id a = events->add("a", true), b = events->add("b", true), c = events->add("c", true),
                 d = events->add("d", true), u = events->add("u"), v = events->add("v"),
                 w = events->add("w"), x = events->add("x");
  automaton_builder bld(events, "trap");
  const state_id q0 = bld.add_state("q0", 0.0), q1 = bld.add_state("q1", 0.3),
                 q2 = bld.add_state("q2", 0.0), q3 = bld.add_state("q3", 1.0),
                 q4 = bld.add_state("q4", -0.5);
  bld.set_initial(q0);
  bld.add_transition(q0, a, q1, 0.45);
  bld.add_transition(q0, b, q2, 0.45);
  bld.add_transition(q1, u, q0, 0.6);
  bld.add_transition(q1, w, q4, 0.3);
  bld.add_transition(q4, x, q0, 0.9);
  bld.add_transition(q2, c, q3, 0.45);
  bld.add_transition(q2, d, q0, 0.45);
  bld.add_transition(q3, v, q0, 0.9);
  trap t{std::move(bld).build(), 0, 0, 0, 0};
  t.a = t.g.find_transition(q0, a);
  t.b = t.g.find_transition(q0, b);
  t.c = t.g.find_transition(q2, c);
  t.d = t.g.find_transition(q2, d);
  return t;
}

struct robot_setup {
  simulator sim;
  identification id;
  double mu_star;
};

const robot_setup& robot_world() {
  static const robot_setup s = [] {
    automaton plant = robot_plant();
    simulator sim(read_scenario(robot_file("scenario.yaml")), plant);
    identification id = identify_by_simulation(sim, 1200, 2005);
    const synthesis_result opt = synthesize(id.plant);
    const double mu = opt.mu[id.plant.initial()];
    return robot_setup{std::move(sim), std::move(id), mu};
  }();
  return s;
}

}  // namespace

TEST(QLearning, TheTrapHasTheHandDerivedOptimum) {
  const trap t = make_trap();
  const synthesis_result r = synthesize(t.g);
  EXPECT_NEAR(r.mu[0], 810.0 / 271.0, 1e-12);
  EXPECT_TRUE(r.policy.enabled[t.b]);
  EXPECT_FALSE(r.policy.enabled[t.a]);
  EXPECT_TRUE(r.policy.enabled[t.c]);
  EXPECT_FALSE(r.policy.enabled[t.d]);
}

TEST(QLearning, ConvergesToTheExactOptimumOnASmallChain) {
  const trap t = make_trap();
  chain_environment env(t.g, 20);
  qlearning_options o;
  o.missions = 3000;
  o.checkpoint_every = 250;
  o.epsilon_half_life = 200;
  o.seed = 11;
  const double mu_star = 810.0 / 271.0;
  const qlearning_result r = q_learn(env, o, mu_star);
  // The greedy policy is the optimum, so its μ is μ* exactly.
  EXPECT_EQ(r.policy, synthesize(t.g).policy);
  EXPECT_NEAR(r.mu_initial, mu_star, 1e-12);
  EXPECT_EQ(r.table_size, 4u);
  EXPECT_EQ(r.visited_entries, 4u);
  ASSERT_TRUE(r.missions_to_stay.has_value());
  EXPECT_LT(*r.missions_to_stay, o.missions);
  EXPECT_NEAR(r.curve.front().gap, (mu_star - measure(t.g).mu[0]) / mu_star, 1e-12);
}

TEST(QLearning, QValuesApproachTheirFixedPoint) {
  // Q(s, a) = T(s)·μ*(δ(s, a)) (docs/learning.md), with μ* from exact fractions:
  // μ(q3) = 1000/271, μ(q0) = 810/271, μ(q1) = 0.15 + 0.87·μ(q0).
  const trap t = make_trap();
  chain_environment env(t.g, 20);
  qlearning_options o;
  o.missions = 20000;
  o.checkpoint_every = 20000;
  o.epsilon_half_life = 200;
  o.seed = 5;
  q_learner q(t.g, total_costs(t.g), o);
  q.start_run();
  state_id s = t.g.initial();
  for (std::size_t i = 0; i < o.missions; ++i) env.run_mission(q, i, o.seed, s);
  const double mu0 = 810.0 / 271.0, mu3 = 1000.0 / 271.0, mu1 = 0.15 + 0.87 * mu0;
  EXPECT_NEAR(q.q(t.b), 0.9 * 0.9 * mu3, 0.03);  // 0.9·μ(q2), μ(q2) = 0.9·μ(q3)
  EXPECT_NEAR(q.q(t.a), 0.9 * mu1, 0.03);
  EXPECT_NEAR(q.q(t.c), 0.9 * mu3, 0.03);
  EXPECT_NEAR(q.q(t.d), 0.9 * mu0, 0.03);
  EXPECT_GT(q.updates(t.b), q.updates(t.a));  // exploitation dominates
  EXPECT_EQ(q.greedy(), synthesize(t.g).policy);
}

TEST(QLearning, MatchesTheSingleChoiceOptimumOnRandomPlants) {
  // Mixed states (controllable and uncontrollable events) included: the learner's action is one
  // controllable event, so its optimum is synthesize(..., single = true).
  for (std::uint64_t seed : {3u, 8u, 21u}) {
    const automaton g = random_plant(6, 4, 2, 0.6, seed);
    synthesis_options so;
    so.single = true;
    const synthesis_result best = synthesize(g, so);
    const double mu_star = best.mu[g.initial()];
    chain_environment env(g, 30);
    qlearning_options o;
    o.missions = 6000;
    o.checkpoint_every = 1000;
    o.epsilon_half_life = 300;
    o.seed = seed;
    const qlearning_result r = q_learn(env, o, mu_star);
    EXPECT_NEAR(r.mu_initial, mu_star, 0.01 * std::abs(mu_star) + 1e-9) << "seed " << seed;
    EXPECT_LE(r.curve.back().gap, r.curve.front().gap + 1e-12) << "seed " << seed;
  }
}

TEST(QLearning, GreedyMuApproachesMuStarInTheRobotSimulator) {
  const robot_setup& w = robot_world();
  qlearning_options o;
  o.missions = 12000;
  o.checkpoint_every = 100;
  o.seed = 2006;
  const qlearning_result r = q_learn(w.sim, w.id.plant, o, w.mu_star);
  ASSERT_EQ(r.curve.size(), 121u);
  // The mean gap over four consecutive quarters of the curve falls quarter by quarter.
  std::vector<double> quarter;
  const std::size_t n = (r.curve.size() - 1) / 4;
  for (std::size_t k = 0; k < 4; ++k) {
    double sum = 0.0;
    for (std::size_t i = 1 + k * n; i < 1 + (k + 1) * n; ++i) sum += r.curve[i].gap;
    quarter.push_back(sum / static_cast<double>(n));
  }
  for (std::size_t k = 1; k < 4; ++k) EXPECT_LE(quarter[k], quarter[k - 1]) << "quarter " << k;
  EXPECT_GT(r.curve.front().gap, 0.5);   // the null supervisor is far from μ*
  EXPECT_LT(r.curve.back().gap, 0.05);   // within 5% at the end
  EXPECT_GE(r.curve.back().gap, -1e-9);  // and never above the optimum
  ASSERT_TRUE(r.missions_to_target.has_value());
  ASSERT_TRUE(r.missions_to_stay.has_value());
  EXPECT_LE(*r.missions_to_target, *r.missions_to_stay);
  // The events counted are the simulator's.
  EXPECT_GT(r.events, 10 * o.missions);
  EXPECT_EQ(r.table_size, 106u);
}

TEST(QLearning, TheSameSeedLearnsTheSameAndAnotherSeedDifferently) {
  const trap t = make_trap();
  chain_environment env(t.g, 20);
  qlearning_options o;
  o.missions = 300;
  o.checkpoint_every = 10;
  o.seed = 1;
  const std::string a = learning_curve_csv(q_learn(env, o));
  const std::string b = learning_curve_csv(q_learn(env, o));
  EXPECT_EQ(a, b);
  o.seed = 2;
  EXPECT_NE(a, learning_curve_csv(q_learn(env, o)));
  EXPECT_EQ(a.substr(0, a.find('\n')),
            "missions,events,exploration,mu_greedy,mean_performance,gap");
}

TEST(QLearning, AFreshLearnerIsTheNullSupervisorAndAFrozenOneDoesNotLearn) {
  const trap t = make_trap();
  qlearning_options o;
  q_learner q(t.g, total_costs(t.g), o);
  EXPECT_EQ(q.greedy(), permissive(t.g));  // every tie enabled
  EXPECT_DOUBLE_EQ(q.epsilon_at(1), 1.0);
  EXPECT_DOUBLE_EQ(q.epsilon_at(2001), 0.5);  // the default half life is 2000 decisions
  chain_environment env(t.g, 50);
  q.set_learning(false);
  q.start_run();
  state_id s = t.g.initial();
  for (std::size_t i = 0; i < 20; ++i) env.run_mission(q, i, 3, s);
  EXPECT_EQ(q.total_updates(), 0u);
  EXPECT_EQ(q.decisions(), 0u);
  for (std::size_t k = 0; k < t.g.num_transitions(); ++k) EXPECT_EQ(q.q(k), o.initial_q);
}

TEST(QLearning, OptionsAndInputsAreChecked) {
  const trap t = make_trap();
  auto message = [&](qlearning_options o) {
    return message_of<model_error>([&] { q_learner q(t.g, total_costs(t.g), o); });
  };
  qlearning_options o;
  o.learning_rate_exponent = 0.5;
  EXPECT_EQ(message(o), "Q-learning: learning_rate_exponent must be in (0.5, 1], got 0.5");
  o = {};
  o.epsilon_start = 1.5;
  EXPECT_EQ(message(o), "Q-learning: epsilon_start must be in [0, 1], got 1.5");
  o = {};
  o.checkpoint_every = 0;
  EXPECT_EQ(message(o), "Q-learning: checkpoint_every must be at least 1");
  o = {};
  o.learning_rate_scale = 0.5;
  EXPECT_EQ(message(o), "Q-learning: learning_rate_scale must be at least 1, got 0.5");
  EXPECT_THROW(q_learner(t.g, std::vector<double>(2, 0.9), {}), model_error);
  EXPECT_THROW(q_learner(t.g, std::vector<double>(t.g.num_states(), 1.0), {}), model_error);
  EXPECT_THROW(chain_environment(t.g, 0), model_error);
  // The costed plant must be the simulator's.
  const robot_setup& w = robot_world();
  EXPECT_THROW(q_learn(w.sim, t.g, {}), model_error);
}
