// Synthesis: exact answers on the counterexample of docs/theory.md §4, brute force over every
// supervisor of small random plants, monotonicity, the certificate and the closed loop.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "musel/error.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/dot.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/supervisor.hpp"
#include "musel/synth/synthesize.hpp"

#include "support/models.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

synthesis_options with(synthesis_rule rule, convention c, bool single = false) {
  synthesis_options o;
  o.rule = rule;
  o.conv = c;
  o.single = single;
  return o;
}

std::vector<std::string> enabled_names(const automaton& g, const state_feedback& f, state_id s) {
  std::vector<std::string> out;
  for (event_id e : enabled_controllable(g, f, s)) out.push_back(g.events().name(e));
  return out;
}

// μ = (I − Π)⁻¹χ by Gaussian elimination with partial pivoting: an implementation
// independent of musel's solvers, for the brute force.
std::vector<double> dense_solve(std::vector<std::vector<double>> pi, std::vector<double> chi) {
  const std::size_t n = chi.size();
  std::vector<std::vector<double>> a(n, std::vector<double>(n + 1));
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) a[i][j] = (i == j ? 1.0 : 0.0) - pi[i][j];
    a[i][n] = chi[i];
  }
  for (std::size_t c = 0; c < n; ++c) {
    std::size_t p = c;
    for (std::size_t r = c + 1; r < n; ++r)
      if (std::abs(a[r][c]) > std::abs(a[p][c])) p = r;
    std::swap(a[c], a[p]);
    for (std::size_t r = 0; r < n; ++r) {
      if (r == c) continue;
      const double f = a[r][c] / a[c][c];
      for (std::size_t k = c; k <= n; ++k) a[r][k] -= f * a[c][k];
    }
  }
  std::vector<double> mu(n);
  for (std::size_t i = 0; i < n; ++i) mu[i] = a[i][n] / a[i][i];
  return mu;
}

// One Π row of a state for a given enabled mask of its controllable transitions, derived
// from docs/theory.md §3 directly (not through apply()).
std::vector<double> pi_row(const automaton& g, state_id s, const std::vector<std::size_t>& ctrl,
                           unsigned mask, convention c) {
  std::vector<double> row(g.num_states(), 0.0);
  const auto off = g.offsets();
  double total = 0, on_mass = 0, off_mass = 0;
  std::vector<std::pair<state_id, double>> on;
  for (auto i = off[s]; i < off[s + 1]; ++i) {
    total += g.costs()[i];
    auto it = std::find(ctrl.begin(), ctrl.end(), i);
    bool enabled = it == ctrl.end() || ((mask >> (it - ctrl.begin())) & 1u);
    if (enabled) {
      on.emplace_back(g.transitions()[i].target, g.costs()[i]);
      on_mass += g.costs()[i];
    } else {
      off_mass += g.costs()[i];
    }
  }
  const double scale = c == convention::redistribute && on_mass > 0 ? total / on_mass : 1.0;
  for (auto [t, p] : on) row[t] += p * scale;
  if (c == convention::selfloop) row[s] += off_mass;
  return row;
}

struct brute_force_result {
  std::vector<double> best;  // elementwise max over all supervisors
  std::size_t supervisors = 0;
};

// Every supervisor in the action space, or nullopt when there are more than `limit`.
std::optional<brute_force_result> brute_force(const automaton& g, convention c, bool single,
                                              bool allow_deadlock, std::size_t limit) {
  const std::size_t n = g.num_states();
  std::vector<std::vector<std::size_t>> ctrl(n);
  std::vector<std::vector<unsigned>> actions(n);
  std::size_t count = 1;
  for (state_id s = 0; s < n; ++s) {
    bool unc = false;
    for (auto i = g.offsets()[s]; i < g.offsets()[s + 1]; ++i) {
      if (g.events().controllable(g.transitions()[i].event))
        ctrl[s].push_back(i);
      else
        unc = true;
    }
    const std::size_t k = ctrl[s].size();
    for (unsigned m = 0; m < (1u << k); ++m) {
      const int bits = __builtin_popcount(m);
      if (k > 0 && single && bits != 1) continue;
      if (k > 0 && !single && bits == 0 && !unc && !allow_deadlock) continue;
      actions[s].push_back(m);
    }
    count *= actions[s].size();
    if (count > limit) return std::nullopt;
  }
  std::vector<std::vector<std::vector<double>>> rows(n);
  for (state_id s = 0; s < n; ++s)
    for (unsigned m : actions[s]) rows[s].push_back(pi_row(g, s, ctrl[s], m, c));
  brute_force_result r;
  r.best.assign(n, -1e300);
  std::vector<std::size_t> pick(n, 0);
  std::vector<double> chi(g.chi().begin(), g.chi().end());
  for (;;) {
    std::vector<std::vector<double>> pi(n);
    for (state_id s = 0; s < n; ++s) pi[s] = rows[s][pick[s]];
    auto mu = dense_solve(pi, chi);
    for (state_id s = 0; s < n; ++s) r.best[s] = std::max(r.best[s], mu[s]);
    ++r.supervisors;
    std::size_t s = 0;
    while (s < n && ++pick[s] == actions[s].size()) pick[s++] = 0;
    if (s == n) break;
  }
  return r;
}

}  // namespace

TEST(Convention, Names) {
  EXPECT_EQ(parse_convention("selfloop"), convention::selfloop);
  EXPECT_EQ(to_string(convention::redistribute), "redistribute");
  EXPECT_THROW(parse_convention("self-loop"), model_error);
  EXPECT_EQ(parse_synthesis_rule("paper"), synthesis_rule::paper);
  EXPECT_THROW(parse_synthesis_rule("optimum"), model_error);
}

TEST(Counterexample, PaperRuleEndsAtMinus54Over55) {
  automaton g = example_plant("counterexample.yaml");
  synthesis_result r = synthesize(g, with(synthesis_rule::paper, convention::redistribute));
  const state_id q0 = *g.find_state("q0");
  ASSERT_TRUE(r.converged);
  ASSERT_EQ(r.iterations.size(), 2u);
  EXPECT_NEAR(r.iterations[0].mu_initial, -2.0 / 11, 1e-12);   // μ⁰: the plant
  EXPECT_NEAR(r.iterations[1].mu_initial, -54.0 / 55, 1e-12);  // keeps only a
  EXPECT_EQ(r.iterations[1].changed, 1u);
  EXPECT_GT(r.iterations[1].largest_decrease, 0.7);  // Theorem 4.3 fails
  EXPECT_NEAR(r.mu[q0], -54.0 / 55, 1e-12);
  EXPECT_EQ(enabled_names(g, r.policy, q0), std::vector<std::string>{"a"});
  EXPECT_GT(r.certificate, 0.1);  // far from optimal, and it says so
  EXPECT_EQ(r.certificate_state, q0);
  EXPECT_FALSE(r.warnings.empty());
  std::printf("paper rule: mu^k(q0) =");
  for (const auto& it : r.iterations) std::printf(" %.12g", it.mu_initial);
  std::printf(" (-54/55 = %.12g), certificate %.6g\n", -54.0 / 55, r.certificate);
}

TEST(Counterexample, OptimalEnablesEverything) {
  automaton g = example_plant("counterexample.yaml");
  synthesis_result r = synthesize(g, with(synthesis_rule::optimal, convention::redistribute));
  const state_id q0 = *g.find_state("q0");
  ASSERT_TRUE(r.converged);
  EXPECT_EQ(r.iterations.size(), 1u);
  EXPECT_NEAR(r.mu[q0], -2.0 / 11, 1e-12);
  EXPECT_EQ(r.policy, permissive(g));
  EXPECT_LE(r.certificate, 1e-9);
  EXPECT_TRUE(r.warnings.empty());
  std::printf("optimal: mu(q0) = %.12g (-2/11 = %.12g), certificate %.3g\n", r.mu[q0], -2.0 / 11,
              r.certificate);
}

TEST(Counterexample, SingleKeepsB) {
  automaton g = example_plant("counterexample.yaml");
  synthesis_result r =
      synthesize(g, with(synthesis_rule::optimal, convention::redistribute, /*single=*/true));
  const state_id q0 = *g.find_state("q0");
  ASSERT_TRUE(r.converged);
  EXPECT_NEAR(r.mu[q0], -9.0 / 22, 1e-12);
  EXPECT_EQ(enabled_names(g, r.policy, q0), std::vector<std::string>{"b"});
  EXPECT_LE(r.certificate, 1e-9);
  std::printf("single: mu(q0) = %.12g (-9/22 = %.12g) keeping b\n", r.mu[q0], -9.0 / 22);
}

TEST(Counterexample, SelfLoopConvention) {
  automaton g = example_plant("counterexample.yaml");
  const state_id q0 = *g.find_state("q0");
  synthesis_result paper = synthesize(g, with(synthesis_rule::paper, convention::selfloop));
  // Keeping a only: b's 0.4 waits at q0, μ0 = 0.1μ1 + 0.4μ3 + 0.4μ0 gives −6/7.
  EXPECT_NEAR(paper.mu[q0], -6.0 / 7, 1e-12);
  synthesis_result opt = synthesize(g, with(synthesis_rule::optimal, convention::selfloop));
  EXPECT_NEAR(opt.mu[q0], -2.0 / 11, 1e-12);
  EXPECT_LE(opt.certificate, 1e-9);

  // The closed loop of "a only": b's cost becomes a "(disabled)" self-loop of cost 0.4.
  closed_loop cl = apply(g, paper.policy, convention::selfloop);
  auto wait = cl.loop.events().find(std::string(disabled_event_name));
  ASSERT_TRUE(wait.has_value());
  EXPECT_FALSE(cl.loop.events().controllable(*wait));
  std::size_t i = cl.loop.find_transition(q0, *wait);
  ASSERT_NE(i, automaton::npos);
  EXPECT_EQ(cl.loop.transitions()[i].target, q0);
  EXPECT_NEAR(cl.loop.costs()[i], 0.4, 1e-15);
  EXPECT_EQ(cl.plant_transition[i], automaton::npos);
  EXPECT_EQ(cl.loop.next(q0, *g.events().find("b")), no_state);
  EXPECT_NEAR(measure(cl.loop).mu[q0], -6.0 / 7, 1e-12);
}

TEST(ClosedLoop, RedistributeKeepsTotalsAndRoundTrips) {
  automaton g = example_plant("counterexample.yaml");
  const state_id q0 = *g.find_state("q0");
  state_feedback keep_b = state_feedback_from_names(g, {{"q0", {"b"}}});
  closed_loop cl = apply(g, keep_b, convention::redistribute);
  EXPECT_EQ(cl.loop.num_states(), g.num_states());
  EXPECT_EQ(cl.loop.num_transitions(), g.num_transitions() - 1);
  EXPECT_NEAR(total_costs(cl.loop)[q0], 0.9, 1e-15);  // T(q) unchanged
  EXPECT_NEAR(cl.loop.costs()[cl.loop.find_transition(q0, *g.events().find("b"))], 0.45, 1e-15);
  ASSERT_EQ(cl.disabled.size(), 1u);
  EXPECT_EQ(cl.disabled[0].state, q0);
  // Written as a model file and read back, it measures the same.
  automaton back = build_plant(parse_model_yaml(to_yaml(cl.loop), "closed.yaml"));
  EXPECT_NEAR(measure(back).mu[*back.find_state("q0")], -9.0 / 22, 1e-12);
  // DOT shows the disabled transition dashed.
  std::string dot = closed_loop_dot(g, cl);
  EXPECT_NE(dot.find("dashed"), std::string::npos);
}

TEST(ClosedLoop, FeedbackMustKeepUncontrollableEvents) {
  automaton g = example_plant("counterexample.yaml");
  state_feedback f = permissive(g);
  f.enabled[g.find_transition(*g.find_state("q0"), *g.events().find("u"))] = false;
  EXPECT_THROW(apply(g, f, convention::redistribute), model_error);
  EXPECT_THROW(state_feedback_from_names(g, {{"q0", {"u"}}}), model_error);
  try {
    state_feedback_from_names(g, {{"q9", {}}});
    FAIL();
  } catch (const model_error& e) {
    EXPECT_NE(std::string(e.what()).find("no state 'q9'"), std::string::npos);
  }
}

TEST(ClosedLoop, PolicyJsonRoundTrip) {
  automaton g = example_plant("counterexample.yaml");
  state_feedback f =
      parse_state_feedback_json(g, R"({"rule": "paper", "enabled": {"q0": ["a"]}})", "p.json");
  EXPECT_EQ(enabled_names(g, f, *g.find_state("q0")), std::vector<std::string>{"a"});
  try {
    parse_state_feedback_json(g, "{\n  \"enabled\": {,}\n}", "p.json");
    FAIL();
  } catch (const parse_error& e) {
    EXPECT_EQ(e.diagnostics().at(0).line, 2);
  }
}

TEST(ClosedLoop, WrittenPolicyJsonReadsBackToTheSameFeedback) {
  // The robot's optimum, written as policy JSON (what the Enki test bed hands the DCM) and
  // read back; and the paper's rule on the counterexample, which disables b.
  const automaton robot = costed_robot_plant();
  const synthesis_result opt = synthesize(robot);
  const std::string text = state_feedback_json(robot, opt.policy);
  EXPECT_EQ(parse_state_feedback_json(robot, text, "opt.json"), opt.policy);
  automaton g = example_plant("counterexample.yaml");
  synthesis_options paper;
  paper.rule = synthesis_rule::paper;
  const synthesis_result p = synthesize(g, paper);
  EXPECT_NE(p.policy, permissive(g));
  EXPECT_EQ(parse_state_feedback_json(g, state_feedback_json(g, p.policy), "p.json"), p.policy);
}

TEST(ClosedLoop, SupervisorAutomatonProduct) {
  automaton g = example_plant("counterexample.yaml");
  // A one-state supervisor that never allows b: b in its alphabet, no b transition.
  automaton_builder b(g.events_ptr(), "no-b");
  state_id s = b.add_state("s");
  for (const char* e : {"a", "u", "r"}) b.add_transition(s, *g.events().find(e), s);
  b.add_to_alphabet(*g.events().find("b"));
  b.set_initial(s);
  automaton sup = std::move(b).build();
  closed_loop cl = apply(g, sup, convention::redistribute);
  EXPECT_FALSE(cl.on_plant_states);
  EXPECT_EQ(cl.loop.num_states(), 3u);  // q2 is no longer reachable
  EXPECT_TRUE(cl.loop.find_state("q0|s").has_value());
  EXPECT_NEAR(measure(cl.loop).mu[cl.loop.initial()], -54.0 / 55, 1e-12);
  EXPECT_NE(closed_loop_dot(g, cl).find("q2 (disabled)"), std::string::npos);

  // Matches the same supervisor given as state feedback, along every common string.
  closed_loop fb =
      apply(g, state_feedback_from_names(g, {{"q0", {"a"}}}), convention::redistribute);
  dominance d = compare_closed_loops(cl, measure(cl.loop).mu, fb, measure(fb.loop).mu);
  EXPECT_TRUE(d.first_dominates);
  EXPECT_TRUE(d.second_dominates);
  EXPECT_EQ(d.pairs, 3u);

  // A supervisor that blocks the uncontrollable u is rejected, naming the states.
  automaton_builder b2(g.events_ptr(), "no-u");
  state_id s2 = b2.add_state("s");
  for (const char* e : {"a", "b", "r"}) b2.add_transition(s2, *g.events().find(e), s2);
  b2.add_to_alphabet(*g.events().find("u"));
  b2.set_initial(s2);
  automaton bad = std::move(b2).build();
  try {
    apply(g, bad, convention::redistribute);
    FAIL();
  } catch (const model_error& e) {
    EXPECT_NE(std::string(e.what()).find("uncontrollable event 'u' at plant state 'q0'"),
              std::string::npos);
  }
}

TEST(ClosedLoop, OptimalDominatesPaper) {
  automaton g = example_plant("counterexample.yaml");
  auto paper = synthesize(g, with(synthesis_rule::paper, convention::redistribute));
  auto opt = synthesize(g, with(synthesis_rule::optimal, convention::redistribute));
  closed_loop a = apply(g, opt.policy, convention::redistribute);
  closed_loop b = apply(g, paper.policy, convention::redistribute);
  dominance d = compare_closed_loops(a, opt.mu, b, paper.mu);
  EXPECT_TRUE(d.first_dominates);
  EXPECT_FALSE(d.second_dominates);
  EXPECT_NEAR(d.largest_gain, -2.0 / 11 + 54.0 / 55, 1e-12);
}

TEST(ClosedLoop, CompareLoopsMeasuresEveryLoopAndComparesEveryPair) {
  automaton g = example_plant("counterexample.yaml");
  auto paper = synthesize(g, with(synthesis_rule::paper, convention::redistribute));
  auto opt = synthesize(g, with(synthesis_rule::optimal, convention::redistribute));
  const loop_comparison c = compare_loops(
      {{"optimal", "synthesized", "", apply(g, opt.policy, convention::redistribute), {}},
       {"paper", "synthesized", "", apply(g, paper.policy, convention::redistribute), {}}});
  ASSERT_EQ(c.loops.size(), 2u);
  EXPECT_EQ(c.loops[0].mu, opt.mu);  // the measure of each loop, filled in
  EXPECT_EQ(c.loops[1].mu, paper.mu);
  // Both orders, as compare_closed_loops gives them.
  EXPECT_TRUE(c.pairs[0][1].first_dominates);
  EXPECT_FALSE(c.pairs[0][1].second_dominates);
  EXPECT_NEAR(c.pairs[0][1].largest_gain, -2.0 / 11 + 54.0 / 55, 1e-12);
  EXPECT_TRUE(c.pairs[1][0].second_dominates);
  EXPECT_NEAR(c.pairs[1][0].largest_loss, -2.0 / 11 + 54.0 / 55, 1e-12);
}

TEST(Synthesis, NoControllableEventsGivesThePlant) {
  for (convention c : {convention::redistribute, convention::selfloop})
    for (synthesis_rule rule : {synthesis_rule::paper, synthesis_rule::optimal})
      for (bool single : {false, true}) {
        automaton g = random_plant(5, 3, 0, 0.7, 11);
        auto r = synthesize(g, with(rule, c, single));
        EXPECT_TRUE(r.converged);
        EXPECT_EQ(r.iterations.size(), 1u);
        EXPECT_EQ(r.policy, permissive(g));
        closed_loop cl = apply(g, r.policy, c);
        ASSERT_EQ(cl.loop.num_transitions(), g.num_transitions());
        for (std::size_t i = 0; i < g.num_transitions(); ++i) {
          EXPECT_EQ(cl.loop.transitions()[i], g.transitions()[i]);
          EXPECT_EQ(cl.loop.costs()[i], g.costs()[i]);  // bit for bit
        }
        auto plain = measure(g).mu;
        for (state_id s = 0; s < g.num_states(); ++s) EXPECT_NEAR(r.mu[s], plain[s], 1e-12);
        EXPECT_LE(std::abs(r.certificate), 1e-12);
      }
}

TEST(Synthesis, IterationCapWarns) {
  automaton g = example_plant("counterexample.yaml");
  synthesis_options o = with(synthesis_rule::paper, convention::redistribute);
  o.max_iterations = 1;
  auto r = synthesize(g, o);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.iterations.size(), 1u);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings[0].find("max-iterations"), std::string::npos);
}

TEST(Synthesis, DeadlockRule) {
  // q0 has only controllable events, both leading to bad states: without --allow-deadlock
  // one must stay enabled (the less bad one); with it, both go and θ(q0) becomes 1.
  auto ev = std::make_shared<event_table>();
  event_id a = ev->add("a", true), b = ev->add("b", true), r = ev->add("r");
  automaton_builder bld(ev, "deadlock");
  state_id q0 = bld.add_state("q0", 0.1), q1 = bld.add_state("q1", -1),
           q2 = bld.add_state("q2", -0.5);
  bld.add_transition(q0, a, q1, 0.5);
  bld.add_transition(q0, b, q2, 0.3);
  bld.add_transition(q1, r, q0, 0.5);
  bld.add_transition(q2, r, q0, 0.5);
  bld.set_initial(q0);
  automaton g = std::move(bld).build();
  for (convention c : {convention::redistribute, convention::selfloop}) {
    auto keep = synthesize(g, with(synthesis_rule::optimal, c));
    EXPECT_EQ(enabled_names(g, keep.policy, q0), std::vector<std::string>{"b"});
    EXPECT_LE(keep.certificate, 1e-9);
    synthesis_options o = with(synthesis_rule::optimal, c);
    o.allow_deadlock = true;
    auto dead = synthesize(g, o);
    EXPECT_TRUE(enabled_names(g, dead.policy, q0).empty());
    EXPECT_NEAR(dead.mu[q0], c == convention::redistribute ? 0.1 : 0.1 / (1 - 0.8), 1e-12);
    EXPECT_GT(dead.mu[q0], keep.mu[q0]);
  }
}

// The core cross-check: on seeded random plants, `optimal` equals the elementwise best of all
// supervisors (found by enumeration), is never below `paper`, increases monotonically, stops
// within its bound and certifies itself.
TEST(Synthesis, BruteForceOnRandomPlants) {
  std::size_t plants = 0, supervisors = 0, max_iters_redistribute = 0, max_iters_selfloop = 0;
  std::size_t paper_suboptimal = 0, paper_not_monotone = 0;
  double worst_gap = 0, worst_cert = -1;
  for (std::uint64_t seed = 1; seed <= 150; ++seed) {
    const std::size_t n = 2 + seed % 5;  // 2..6 states
    automaton g = random_plant(n, 4, 3, 0.55 + 0.05 * static_cast<double>(seed % 6), seed);
    for (convention c : {convention::redistribute, convention::selfloop})
      for (int variant = 0; variant < 3; ++variant) {
        const bool single = variant == 1;
        const bool allow_deadlock = variant == 2;
        auto bf = brute_force(g, c, single, allow_deadlock, 40000);
        if (!bf) continue;
        ++plants;
        supervisors += bf->supervisors;
        synthesis_options o = with(synthesis_rule::optimal, c, single);
        o.allow_deadlock = allow_deadlock;
        std::vector<std::vector<double>> history;
        o.on_iteration = [&](const synthesis_iteration&, std::span<const double> mu) {
          history.emplace_back(mu.begin(), mu.end());
        };
        auto r = synthesize(g, o);
        SCOPED_TRACE(::testing::Message()
                     << "seed " << seed << " " << to_string(c) << (single ? " single" : "")
                     << (allow_deadlock ? " allow-deadlock" : ""));
        ASSERT_TRUE(r.converged);
        for (state_id s = 0; s < n; ++s) {
          EXPECT_NEAR(r.mu[s], bf->best[s], 1e-9) << "state " << s;
          worst_gap = std::max(worst_gap, std::abs(r.mu[s] - bf->best[s]));
        }
        EXPECT_LE(r.certificate, o.tolerance);
        worst_cert = std::max(worst_cert, r.certificate);
        // Monotone from the first policy in the action space on (with --single the plant,
        // k = 0, is outside it).
        for (std::size_t k = single ? 2 : 1; k < history.size(); ++k)
          for (state_id s = 0; s < n; ++s) EXPECT_GE(history[k][s], history[k - 1][s] - 1e-10);
        EXPECT_LE(r.iterations.size(), bf->supervisors + 1);
        if (c == convention::selfloop && !single) {
          EXPECT_LE(r.iterations.size(), n + 1);
        }
        auto& mx = c == convention::redistribute ? max_iters_redistribute : max_iters_selfloop;
        mx = std::max(mx, r.iterations.size());
        // μ is the μ of the closed loop that apply() writes.
        auto check = measure(apply(g, r.policy, c).loop).mu;
        for (state_id s = 0; s < n; ++s) EXPECT_NEAR(check[s], r.mu[s], 1e-10);

        if (variant == 0) {
          auto p = synthesize(g, with(synthesis_rule::paper, c));
          bool below = false;
          for (state_id s = 0; s < n; ++s) {
            EXPECT_GE(r.mu[s], p.mu[s] - 1e-10);
            below |= p.mu[s] < r.mu[s] - 1e-9;
          }
          paper_suboptimal += below;
          for (const auto& it : p.iterations) paper_not_monotone += it.largest_decrease > 1e-9;
        }
      }
  }
  std::printf(
      "brute force: %zu (plant, convention, action space) cases, %zu supervisors enumerated; "
      "worst |optimal - best| %.3g, worst certificate %.3g; policy evaluations at most %zu "
      "(redistribute), %zu (selfloop); paper rule below optimal in %zu cases, non-monotone "
      "steps %zu\n",
      plants, supervisors, worst_gap, worst_cert, max_iters_redistribute, max_iters_selfloop,
      paper_suboptimal, paper_not_monotone);
  EXPECT_GT(plants, 200u);
  EXPECT_GT(paper_suboptimal, 0u);  // the paper's rule does lose on random plants
}

// Inexact policy iteration (evaluations before the last solved loosely; iterative solver forced
// on small plants so that it applies) ends where exact policy iteration ends: the same policy,
// μ within the two certified bounds, a certificate within the tolerance, and on plants small
// enough to enumerate, the brute-force optimum.
TEST(Synthesis, InexactPolicyIterationMatchesExactAndBruteForce) {
  std::size_t cases = 0, enumerated = 0, evaluations_exact = 0, evaluations_inexact = 0;
  std::size_t steps_exact = 0, steps_inexact = 0, confirmations = 0;
  for (std::uint64_t seed = 1; seed <= 60; ++seed) {
    const std::size_t n = seed <= 30 ? 2 + seed % 5 : 40 + 7 * (seed % 9);
    automaton g = random_plant(n, 4, 3, 0.55 + 0.05 * static_cast<double>(seed % 6), 500 + seed);
    for (convention c : {convention::redistribute, convention::selfloop}) {
      SCOPED_TRACE(::testing::Message() << "seed " << seed << " " << to_string(c));
      synthesis_options o = with(synthesis_rule::optimal, c);
      o.measure.method = solver_method::bicgstab;
      o.inexact_ratio = 0.0;
      const auto exact = synthesize(g, o);
      o.inexact_ratio = 1e-2;
      const auto inexact = synthesize(g, o);
      ASSERT_TRUE(exact.converged);
      ASSERT_TRUE(inexact.converged);
      EXPECT_TRUE(inexact.warnings.empty()) << inexact.warnings.front();
      EXPECT_EQ(inexact.policy, exact.policy);
      const double bounds = exact.last_solve.error_bound + inexact.last_solve.error_bound;
      EXPECT_LE(inexact.last_solve.error_bound, 1e-10);
      for (state_id s = 0; s < n; ++s) EXPECT_NEAR(inexact.mu[s], exact.mu[s], bounds + 1e-15);
      EXPECT_LE(inexact.certificate, o.tolerance);
      // The loose evaluations come first, the last is to the full tolerance.
      EXPECT_LE(inexact.iterations.back().error_bound, 1e-10);
      for (const auto& it : inexact.iterations) {
        steps_inexact += it.solver_iterations;
        confirmations += it.k > 0 && it.changed == 0;
      }
      for (const auto& it : exact.iterations) steps_exact += it.solver_iterations;
      evaluations_exact += exact.iterations.size();
      evaluations_inexact += inexact.iterations.size();
      ++cases;
      if (auto bf = brute_force(g, c, false, false, 40000)) {
        ++enumerated;
        for (state_id s = 0; s < n; ++s) EXPECT_NEAR(inexact.mu[s], bf->best[s], 1e-9);
      }
    }
  }
  std::printf(
      "inexact policy iteration: %zu cases (%zu enumerated): evaluations %zu exact, %zu inexact "
      "(%zu confirmations); solver steps %zu exact, %zu inexact\n",
      cases, enumerated, evaluations_exact, evaluations_inexact, confirmations, steps_exact,
      steps_inexact);
  EXPECT_GT(enumerated, 40u);
}

// The direct solver (small plants under the automatic method) and the paper's rule keep exact
// evaluations: the same rows as with inexact_ratio = 0.
TEST(Synthesis, InexactPolicyIterationOnlyWhereEvaluationsAreIterative) {
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    automaton g = random_plant(30, 4, 3, 0.7, 900 + seed);
    for (synthesis_rule rule : {synthesis_rule::optimal, synthesis_rule::paper}) {
      synthesis_options o = with(rule, convention::redistribute);
      const auto a = synthesize(g, o);
      o.inexact_ratio = 0.0;
      const auto b = synthesize(g, o);
      ASSERT_EQ(a.iterations.size(), b.iterations.size());
      EXPECT_EQ(a.mu, b.mu);
      EXPECT_EQ(a.policy, b.policy);
    }
  }
}

TEST(ClosedLoop, SelfLoopOfAClosedLoopReusesTheDisabledEvent) {
  automaton g = example_plant("counterexample.yaml");
  const state_id q0 = *g.find_state("q0");
  closed_loop once = apply(g, state_feedback_from_names(g, {{"q0", {"a"}}}), convention::selfloop);
  // Disabling a as well adds its 0.1 to the existing "(disabled)" self-loop.
  const automaton& h = once.loop;
  closed_loop twice = apply(h, state_feedback_from_names(h, {{"q0", {}}}), convention::selfloop);
  auto wait = twice.loop.events().find(std::string(disabled_event_name));
  ASSERT_TRUE(wait.has_value());
  EXPECT_EQ(twice.loop.events().size(), h.events().size());
  EXPECT_NEAR(twice.loop.costs()[twice.loop.find_transition(q0, *wait)], 0.5, 1e-15);
  // And synthesis on the closed loop works on the same event.
  auto r = synthesize(h, with(synthesis_rule::optimal, convention::selfloop));
  EXPECT_TRUE(r.converged);
  EXPECT_LE(r.certificate, 1e-9);
}

TEST(ClosedLoop, ReadSupervisorTellsPolicyFromModel) {
  automaton g = example_plant("counterexample.yaml");
  const auto dir = scratch_dir();
  write_file_atomically(dir / "policy.json", R"({"rule": "paper", "enabled": {"q0": ["a"]}})");
  supervisor p = read_supervisor(g, dir / "policy.json");
  ASSERT_TRUE(std::holds_alternative<state_feedback>(p));
  EXPECT_NEAR(measure(apply(g, p, convention::redistribute).loop).mu[0], -54.0 / 55, 1e-12);
  // A model file (here the plant itself) is an automaton supervisor: it disables nothing.
  supervisor m = read_supervisor(g, example_file("counterexample.yaml"));
  ASSERT_TRUE(std::holds_alternative<automaton>(m));
  closed_loop cl = apply(g, m, convention::redistribute);
  EXPECT_TRUE(cl.disabled.empty());
  EXPECT_NEAR(measure(cl.loop).mu[cl.loop.initial()], -2.0 / 11, 1e-12);
}

// Warm-started synthesis (synthesis_options::initial_policy): the same optimum from any start
// that fits the plant, in no more evaluations than from the plant when the start is near it.
namespace {

// The plants of the warm-start tests: the costed robot and 20 seeded random plants.
struct named_plant {
  std::string name;
  automaton g;
};
std::vector<named_plant> warm_start_plants() {
  std::vector<named_plant> out;
  out.push_back({"robot", costed_robot_plant()});
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    const std::size_t n = 6 + seed % 7;  // 6..12 states
    out.push_back({"random " + std::to_string(seed),
                   random_plant(n, 5, 3, 0.5 + 0.05 * static_cast<double>(seed % 5), 100 + seed)});
  }
  return out;
}

// g with every cost multiplied by a factor drawn uniformly in [1 − spread, 1 + spread], each
// state's costs then rescaled to the state's old total T(q) (so the costs stay valid).
automaton perturbed(const automaton& g, double spread, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto u = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
  std::vector<double> c(g.costs().begin(), g.costs().end());
  const auto off = g.offsets();
  for (state_id s = 0; s < g.num_states(); ++s) {
    double before = 0, after = 0;
    for (auto i = off[s]; i < off[s + 1]; ++i) {
      before += c[i];
      c[i] *= 1.0 + spread * (2.0 * u() - 1.0);
      after += c[i];
    }
    if (after > 0)
      for (auto i = off[s]; i < off[s + 1]; ++i) c[i] *= before / after;
  }
  automaton h = g;
  h.set_costs(std::move(c));
  return h;
}

// The three action spaces of `optimal` under a convention.
std::vector<synthesis_options> warm_start_variants() {
  std::vector<synthesis_options> out;
  for (convention c : {convention::redistribute, convention::selfloop})
    for (int variant = 0; variant < 3; ++variant) {
      synthesis_options o = with(synthesis_rule::optimal, c, variant == 1);
      o.allow_deadlock = variant == 2;
      out.push_back(o);
    }
  return out;
}

std::string describe(const synthesis_options& o) {
  return to_string(o.conv) + (o.single ? " single" : "") +
         (o.allow_deadlock ? " allow-deadlock" : "");
}

// The warm result is the cold one's optimum: the same policy, or (ties between actions) μ
// equal within 1e-9 everywhere and a certificate within the tolerance. No warning either.
void expect_same_optimum(const synthesis_result& warm, const synthesis_result& cold,
                         const synthesis_options& o) {
  EXPECT_TRUE(warm.converged);
  EXPECT_TRUE(warm.warm_started);
  EXPECT_TRUE(warm.warnings.empty()) << warm.warnings.front();
  EXPECT_LE(warm.certificate, o.tolerance);
  if (warm.policy == cold.policy) return;
  ASSERT_EQ(warm.mu.size(), cold.mu.size());
  for (std::size_t s = 0; s < warm.mu.size(); ++s)
    EXPECT_NEAR(warm.mu[s], cold.mu[s], 1e-9) << "state " << s;
}

}  // namespace

TEST(WarmStart, FromTheOptimumTakesNoStep) {
  std::size_t cases = 0;
  for (const auto& [name, g] : warm_start_plants())
    for (synthesis_options o : warm_start_variants()) {
      SCOPED_TRACE(name + " " + describe(o));
      const synthesis_result cold = synthesize(g, o);
      ASSERT_TRUE(cold.converged);
      o.initial_policy = cold.policy;
      const synthesis_result warm = synthesize(g, o);
      EXPECT_EQ(warm.iterations.size(), 1u);
      EXPECT_EQ(warm.policy, cold.policy);
      expect_same_optimum(warm, cold, o);
      // Row 0 is the start policy's evaluation: the optimum's μ.
      EXPECT_NEAR(warm.iterations[0].mu_initial, cold.mu[g.initial()], 1e-9);
      ++cases;
    }
  EXPECT_EQ(cases, 21u * 6u);
}

TEST(WarmStart, FromTheOptimumOfPerturbedCosts) {
  std::size_t cases = 0, fewer = 0, cold_evals = 0, warm_evals = 0;
  for (const auto& [name, g] : warm_start_plants())
    for (synthesis_options o : warm_start_variants()) {
      SCOPED_TRACE(name + " " + describe(o));
      const automaton moved = perturbed(g, 0.2, 7 + cases);
      const synthesis_result before = synthesize(moved, o);  // the optimum of the old costs
      const synthesis_result cold = synthesize(g, o);
      o.initial_policy = before.policy;
      const synthesis_result warm = synthesize(g, o);
      expect_same_optimum(warm, cold, o);
      EXPECT_LE(warm.iterations.size(), cold.iterations.size());
      fewer += warm.iterations.size() < cold.iterations.size();
      cold_evals += cold.iterations.size();
      warm_evals += warm.iterations.size();
      ++cases;
    }
  std::printf(
      "warm start from the optimum of costs perturbed by up to 20 %%: %zu cases, %zu "
      "policy evaluations cold, %zu warm, fewer in %zu cases\n",
      cases, cold_evals, warm_evals, fewer);
  EXPECT_LT(warm_evals, cold_evals);
}

TEST(WarmStart, FromThePermissivePolicyIsTheColdRun) {
  for (const auto& [name, g] : warm_start_plants())
    for (synthesis_options o : warm_start_variants()) {
      SCOPED_TRACE(name + " " + describe(o));
      const synthesis_result cold = synthesize(g, o);
      o.initial_policy = permissive(g);
      const synthesis_result warm = synthesize(g, o);
      EXPECT_EQ(warm.policy, cold.policy);
      EXPECT_EQ(warm.iterations.size(), cold.iterations.size());
      ASSERT_EQ(warm.mu.size(), cold.mu.size());
      for (std::size_t s = 0; s < warm.mu.size(); ++s) EXPECT_EQ(warm.mu[s], cold.mu[s]);
      EXPECT_EQ(warm.warnings, cold.warnings);
    }
}

// A start outside the action space: every controllable event disabled (a deadlock wherever a
// state has no uncontrollable event) without allow_deadlock, or the plant under single. The
// first step may lose μ there; that is no monotonicity warning, and the end is the optimum.
TEST(WarmStart, OutsideTheActionSpaceStillEndsAtTheOptimum) {
  std::size_t outside = 0;
  for (const auto& [name, g] : warm_start_plants())
    for (synthesis_options o : warm_start_variants()) {
      SCOPED_TRACE(name + " " + describe(o));
      const synthesis_result cold = synthesize(g, o);
      state_feedback none = permissive(g);
      for (std::size_t i = 0; i < g.num_transitions(); ++i)
        if (g.events().controllable(g.transitions()[i].event)) none.enabled[i] = false;
      o.initial_policy = none;
      std::vector<std::vector<double>> history;
      o.on_iteration = [&](const synthesis_iteration&, std::span<const double> mu) {
        history.emplace_back(mu.begin(), mu.end());
      };
      const synthesis_result warm = synthesize(g, o);
      expect_same_optimum(warm, cold, o);
      for (std::size_t k = 2; k < history.size(); ++k)
        for (std::size_t s = 0; s < g.num_states(); ++s) {
          EXPECT_GE(history[k][s], history[k - 1][s] - 1e-10);
        }
      if (history.size() > 1 && warm.iterations[1].largest_decrease > 1e-9) ++outside;
    }
  // The case the warning logic must tolerate does occur: some first step loses.
  EXPECT_GT(outside, 0u);
}

TEST(WarmStart, TheStartMustFitThePlant) {
  const automaton g = costed_robot_plant();
  synthesis_options o;
  state_feedback short_one = permissive(g);
  short_one.enabled.pop_back();
  o.initial_policy = short_one;
  EXPECT_EQ(message_of<model_error>([&] { synthesize(g, o); }),
            "the initial policy does not fit the plant: state feedback has " +
                std::to_string(g.num_transitions() - 1) + " flags for a plant with " +
                std::to_string(g.num_transitions()) + " transitions");
  // The paper's rule ignores the start, but a start that does not fit is still an error.
  o.rule = synthesis_rule::paper;
  EXPECT_NE(message_of<model_error>([&] { synthesize(g, o); }).find("does not fit"),
            std::string::npos);

  o.rule = synthesis_rule::optimal;
  state_feedback bad = permissive(g);
  std::size_t unc = automaton::npos;
  for (std::size_t i = 0; i < g.num_transitions() && unc == automaton::npos; ++i)
    if (!g.events().controllable(g.transitions()[i].event)) unc = i;
  ASSERT_NE(unc, automaton::npos);
  bad.enabled[unc] = false;
  o.initial_policy = bad;
  state_id at = 0;
  while (g.offsets()[at + 1] <= unc) ++at;
  EXPECT_EQ(message_of<model_error>([&] { synthesize(g, o); }),
            "the initial policy does not fit the plant: the supervisor disables the "
            "uncontrollable event '" +
                g.events().name(g.transitions()[unc].event) + "' at state '" + g.state_name(at) +
                "'");
}

TEST(WarmStart, ThePaperRuleIgnoresTheStart) {
  const automaton g = costed_robot_plant();
  synthesis_options o = with(synthesis_rule::paper, convention::redistribute);
  const synthesis_result plain = synthesize(g, o);
  o.initial_policy = synthesize(g).policy;
  const synthesis_result with_start = synthesize(g, o);
  EXPECT_FALSE(with_start.warm_started);
  EXPECT_EQ(with_start.policy, plain.policy);
  EXPECT_EQ(with_start.iterations.size(), plain.iterations.size());
}
