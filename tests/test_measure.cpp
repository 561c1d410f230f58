#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "musel/error.hpp"
#include "musel/generate/generate.hpp"
#include "musel/measure/measure.hpp"

#include "support/fixtures.hpp"

using namespace musel;
using namespace musel::fixtures;

namespace {

struct edge {
  std::string from, event, to;
  double cost;
};

// A plant from named states (with χ) and named edges; events are interned as they appear.
automaton make_plant(const std::vector<std::pair<std::string, double>>& states,
                     const std::vector<edge>& edges, std::string name = "g") {
  auto events = std::make_shared<event_table>();
  for (const auto& e : edges) events->add(e.event);
  automaton_builder b(events, std::move(name));
  for (const auto& [n, chi] : states) b.add_state(n, chi);
  auto id = [&](const std::string& n) {
    for (state_id s = 0; s < states.size(); ++s)
      if (states[s].first == n) return s;
    ADD_FAILURE() << "no state " << n;
    return state_id{0};
  };
  for (const auto& e : edges)
    b.add_transition(id(e.from), *events->find(e.event), id(e.to), e.cost);
  if (!states.empty()) b.set_initial(0);
  return std::move(b).build();
}

// docs/theory.md §2: μi = 0.2 + 0.5 μb, μb = 0.4 μi + 0.1 μd, μd = −1 + 0.6 μi.
// Substituting μd: μb = 0.46 μi − 0.1, so μi = 0.2 + 0.23 μi − 0.05, μi = 0.15/0.77 = 15/77;
// μb = 0.46·15/77 − 0.1 = −0.8/77 = −4/385; μd = −1 + 9/77 = −68/77.
automaton three_state_machine() {
  return make_plant({{"idle", 0.2}, {"busy", 0.0}, {"down", -1.0}}, {{"idle", "a", "busy", 0.5},
                                                                     {"busy", "b", "idle", 0.4},
                                                                     {"busy", "f", "down", 0.1},
                                                                     {"down", "r", "idle", 0.6}});
}
const std::vector<double> three_state_mu = {15.0 / 77, -4.0 / 385, -68.0 / 77};

// Two events p→q (0.3 and 0.2) must add up to Π[p][q] = 0.5:
// μp = 1 + 0.5 μq, μq = −1 + 0.5 μp, so μp = 1 + 0.5(−1 + 0.5 μp) = 0.5 + 0.25 μp,
// μp = 2/3 and μq = −1 + 1/3 = −2/3.
automaton parallel_pair() {
  return make_plant({{"p", 1.0}, {"q", -1.0}},
                    {{"p", "a", "q", 0.3}, {"p", "b", "q", 0.2}, {"q", "c", "p", 0.5}});
}
const std::vector<double> parallel_pair_mu = {2.0 / 3, -2.0 / 3};

// A self-loop, and a state without outgoing transitions (its μ is its χ):
// μ2 = −1; μ1 = 0.5 + 0.8 μ2 = −3/10; μ0 = 0.25 μ0 + 0.5 μ1, so 0.75 μ0 = −0.15, μ0 = −1/5.
automaton loop_and_dead_end() {
  return make_plant({{"s0", 0.0}, {"s1", 0.5}, {"s2", -1.0}},
                    {{"s0", "a", "s0", 0.25}, {"s0", "b", "s1", 0.5}, {"s1", "c", "s2", 0.8}});
}
const std::vector<double> loop_and_dead_end_mu = {-1.0 / 5, -3.0 / 10, -1.0};

// docs/theory.md §4's counterexample plant, everything enabled: μk = χk + 0.5 μ0 for k = 1..3,
// μ0 = 0.1 μ1 + 0.4 μ2 + 0.4 μ3 = 0.1 + 0.2 − 0.4 + (0.05 + 0.2 + 0.2) μ0 = −0.1 + 0.45 μ0,
// so μ0 = −0.1/0.55 = −2/11, μ1 = 1 − 1/11 = 10/11, μ2 = 1/2 − 1/11 = 9/22,
// μ3 = −1 − 1/11 = −12/11.
automaton counterexample() {
  return make_plant({{"q0", 0.0}, {"q1", 1.0}, {"q2", 0.5}, {"q3", -1.0}},
                    {{"q0", "a", "q1", 0.1},
                     {"q0", "b", "q2", 0.4},
                     {"q0", "u", "q3", 0.4},
                     {"q1", "v", "q0", 0.5},
                     {"q2", "v", "q0", 0.5},
                     {"q3", "v", "q0", 0.5}});
}
const std::vector<double> counterexample_mu = {-2.0 / 11, 10.0 / 11, 9.0 / 22, -12.0 / 11};

double max_diff(std::span<const double> a, std::span<const double> b) {
  EXPECT_EQ(a.size(), b.size());
  double d = 0.0;
  for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i)
    d = std::max(d, std::abs(a[i] - b[i]));
  return d;
}

struct solver_case {
  solver_method method;
  std::size_t direct_limit;
  std::string label;
};

class EverySolver : public ::testing::TestWithParam<solver_case> {
 protected:
  measure_options options() const {
    measure_options o;
    o.method = GetParam().method;
    o.direct_limit = GetParam().direct_limit;
    return o;
  }
  void expect_exact(const automaton& g, const std::vector<double>& want) {
    const measure_result r = measure(g, options());
    ASSERT_EQ(r.mu.size(), want.size());
    for (std::size_t i = 0; i < want.size(); ++i)
      EXPECT_NEAR(r.mu[i], want[i], 1e-12) << g.state_name(static_cast<state_id>(i));
    EXPECT_EQ(r.report.status, solve_status::converged);
    EXPECT_LE(r.report.error_bound, 1e-12);
    EXPECT_LE(max_diff(r.mu, want), std::max(r.report.error_bound, 1e-15) * 1.01);
    EXPECT_NE(r.report.method, solver_method::automatic);
    if (GetParam().method != solver_method::automatic) {
      EXPECT_EQ(r.report.method, GetParam().method);
    }
  }
};

}  // namespace

TEST_P(EverySolver, ThreeStateMachine) {
  const automaton g = three_state_machine();
  expect_exact(g, three_state_mu);
  const measure_result r = measure(g, options());
  EXPECT_DOUBLE_EQ(r.report.max_row_sum, 0.6);
  EXPECT_FALSE(r.report.ill_conditioned);
  EXPECT_GE(r.report.seconds, r.report.setup_seconds);
}

TEST_P(EverySolver, ParallelTransitionsAddUp) {
  expect_exact(parallel_pair(), parallel_pair_mu);
}

TEST_P(EverySolver, SelfLoopAndDeadEnd) {
  expect_exact(loop_and_dead_end(), loop_and_dead_end_mu);
}

TEST_P(EverySolver, UncontrollableCounterexamplePlant) {
  expect_exact(counterexample(), counterexample_mu);
}

TEST_P(EverySolver, NoTransitionsGivesChi) {
  const automaton g = make_plant({{"x", 0.3}, {"y", -0.7}, {"z", 0.0}}, {});
  expect_exact(g, {0.3, -0.7, 0.0});
}

TEST_P(EverySolver, EmptyPlantGivesEmptyMeasure) {
  const automaton g = make_plant({}, {});
  const measure_result r = measure(g, options());
  EXPECT_TRUE(r.mu.empty());
  EXPECT_EQ(r.report.status, solve_status::converged);
}

// 300000 states in a ring, each with two events to the next state (0.2 + 0.3) and a self-loop
// (0.1), χ = 1 everywhere: by symmetry μ = 1 + 0.6 μ, μ = 5/2. Large enough for the parallel
// builds of Π: the CSR must merge the parallel pair and put the loop on the diagonal, the tiles
// of BiCGSTAB keep both as entries.
TEST_P(EverySolver, LargeRingWithParallelEventsAndLoops) {
  const std::size_t n = 300000;
  auto events = std::make_shared<event_table>();
  events->add("a");
  events->add("b");
  events->add("c");
  automaton::parts p;
  p.events = events;
  p.alphabet = {1, 1, 1};
  for (std::size_t s = 0; s < n; ++s) {
    p.offsets.push_back(p.transitions.size());
    const auto next = static_cast<state_id>((s + 1) % n);
    p.transitions.push_back({0, next});
    p.transitions.push_back({1, next});
    p.transitions.push_back({2, static_cast<state_id>(s)});
    p.costs.insert(p.costs.end(), {0.2, 0.3, 0.1});
  }
  p.offsets.push_back(p.transitions.size());
  p.chi.assign(n, 1.0);
  p.marked.assign(n, 1);
  const automaton g = automaton::from_parts(std::move(p));
  measure_options o = options();
  o.tolerance = 1e-11;
  const measure_result r = measure(g, o);
  ASSERT_EQ(r.mu.size(), n);
  EXPECT_EQ(r.report.status, solve_status::converged);
  EXPECT_LE(max_diff(r.mu, std::vector<double>(n, 2.5)), 1e-11);
  EXPECT_DOUBLE_EQ(r.report.max_row_sum, 0.6000000000000001);
}

INSTANTIATE_TEST_SUITE_P(
    Measure, EverySolver,
    ::testing::Values(solver_case{solver_method::automatic, 20000, "Automatic"},
                      solver_case{solver_method::automatic, 0, "AutomaticIterative"},
                      solver_case{solver_method::direct, 20000, "Direct"},
                      solver_case{solver_method::gauss_seidel, 20000, "GaussSeidel"},
                      solver_case{solver_method::bicgstab, 20000, "Bicgstab"}),
    [](const auto& info) { return info.param.label; });

TEST(Measure, AutomaticPicksDirectThenIterative) {
  const automaton g = random_chain(500, 6, 0.9, 0.99, 0.0, 5);
  measure_options o;
  o.tolerance = 1e-10;
  EXPECT_EQ(measure(g, o).report.method, solver_method::direct);  // default limit 500
  o.direct_limit = 499;
  const measure_result r = measure(g, o);
  EXPECT_EQ(r.report.method, solver_method::bicgstab);
  EXPECT_EQ(r.report.status, solve_status::converged);
}

TEST(Measure, RandomPlantsAgreeWithinCertifiedBounds) {
  int compared = 0;
  for (std::size_t states : {5, 20, 60, 150}) {
    for (std::uint64_t seed = 1; seed <= 10; ++seed) {
      const automaton g = random_plant(states, 4, 2, 0.6, seed * 101 + states);
      measure_options o;
      o.tolerance = 1e-9;
      o.method = solver_method::direct;
      const measure_result d = measure(g, o);
      ASSERT_EQ(d.report.status, solve_status::converged);
      EXPECT_LE(d.report.residual, 1e-14);
      for (auto m : {solver_method::gauss_seidel, solver_method::bicgstab}) {
        o.method = m;
        const measure_result it = measure(g, o);
        ASSERT_EQ(it.report.status, solve_status::converged) << to_string(m) << " " << seed;
        EXPECT_LE(it.report.error_bound, o.tolerance);
        EXPECT_LE(max_diff(it.mu, d.mu), it.report.error_bound + d.report.error_bound)
            << to_string(m) << " states " << states << " seed " << seed;
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 80);
}

// The bound must hold at every stage, not only at convergence: stop the iterative solvers
// early and compare with the direct solution (whose own certified error is ~1e-14).
TEST(Measure, CertifiedBoundBoundsTheTrueError) {
  const automaton g = random_chain(1000, 5, 0.90, 0.99, 0.0, 17);
  measure_options o;
  o.method = solver_method::direct;
  const measure_result d = measure(g, o);
  ASSERT_LE(d.report.error_bound, 1e-12);
  int loose = 0;
  for (auto m : {solver_method::gauss_seidel, solver_method::bicgstab}) {
    for (std::size_t iters : {1, 2, 3, 5, 8, 13, 40, 1000}) {
      o.method = m;
      o.max_iterations = iters;
      o.tolerance = 1e-9;
      const measure_result r = measure(g, o);
      const double err = max_diff(r.mu, d.mu);
      EXPECT_LE(err, r.report.error_bound + d.report.error_bound)
          << to_string(m) << " after " << iters;
      EXPECT_LE(r.report.iterations, iters);
      if (r.report.status == solve_status::not_converged) {
        EXPECT_GT(r.report.error_bound, o.tolerance);
        ++loose;
      } else {
        EXPECT_LE(r.report.error_bound, o.tolerance);
      }
    }
  }
  EXPECT_GE(loose, 6);  // the early stops really were early
}

TEST(Measure, GaussSeidelStopsAtMaxIterations) {
  const automaton g = random_chain(1000, 8, 0.95, 0.99, 0.0, 3);
  measure_options o;
  o.method = solver_method::gauss_seidel;
  o.max_iterations = 4;
  const measure_result r = measure(g, o);
  EXPECT_EQ(r.report.status, solve_status::not_converged);
  EXPECT_EQ(r.report.iterations, 4u);
  EXPECT_EQ(r.report.method, solver_method::gauss_seidel);
}

// A tolerance below what double precision can certify: the solvers go as far as the rounding
// floor of the certificate allows, then say not converged instead of looping on.
TEST(Measure, UnreachableToleranceReportsNotConverged) {
  const automaton g = random_chain(1000, 5, 0.5, 0.9, 0.0, 23);
  measure_options o;
  o.method = solver_method::direct;
  const measure_result d = measure(g, o);
  for (auto m : {solver_method::bicgstab, solver_method::gauss_seidel}) {
    o.method = m;
    o.tolerance = 1e-300;
    const measure_result r = measure(g, o);
    EXPECT_EQ(r.report.status, solve_status::not_converged) << to_string(m);
    EXPECT_EQ(r.report.method, m);
    EXPECT_LT(r.report.iterations, m == solver_method::bicgstab ? 50u : 500u) << to_string(m);
    EXPECT_GT(r.report.error_bound, 0.0);
    EXPECT_LE(r.report.error_bound, 1e-13) << to_string(m);
    EXPECT_LE(max_diff(r.mu, d.mu), r.report.error_bound + d.report.error_bound);
  }
}

// A ring q_s → q_{s−1} of cost 0.9: the spectrum of I − Π is a circle around 1, where
// BiCGSTAB stagnates, while Gauss–Seidel in state order follows the ring and needs a few
// sweeps. BiCGSTAB must notice and hand over (on the large ring from its tiled product to a
// CSR built for the purpose). χ repeats (1, −0.5, 0) around a ring whose length is not a
// multiple of 3. μ_s = χ_s + 0.9 μ_{s−1}: μ_0 = Σ_k 0.9^k χ_{−k} (k < 400 leaves out less
// than 1e-18), then the recurrence, which damps its own rounding.
TEST(Measure, BicgstabStagnationFallsBackToGaussSeidel) {
  for (std::size_t n : {100, 300001}) {
    auto events = std::make_shared<event_table>();
    events->add("a");
    automaton::parts p;
    p.events = events;
    p.alphabet = {1};
    for (std::size_t s = 0; s < n; ++s) {
      p.offsets.push_back(s);
      p.transitions.push_back({0, static_cast<state_id>((s + n - 1) % n)});
      p.costs.push_back(0.9);
      p.chi.push_back(s % 3 == 0 ? 1.0 : (s % 3 == 1 ? -0.5 : 0.0));
      p.marked.push_back(p.chi.back() != 0.0);
    }
    p.offsets.push_back(n);
    const automaton g = automaton::from_parts(std::move(p));
    std::vector<double> want(n, 0.0);
    double w = 1.0;
    for (std::size_t k = 0; k < 400; ++k, w *= 0.9) want[0] += w * g.chi((n - k % n) % n);
    for (std::size_t s = 1; s < n; ++s) want[s] = g.chi(s) + 0.9 * want[s - 1];
    measure_options o;
    o.method = solver_method::bicgstab;
    o.tolerance = 1e-10;
    const measure_result r = measure(g, o);
    EXPECT_EQ(r.report.method, solver_method::gauss_seidel) << n;
    EXPECT_EQ(r.report.status, solve_status::converged) << n;
    EXPECT_LE(max_diff(r.mu, want), 1e-10) << n;
  }
}

TEST(Measure, WarmStartReducesIterations) {
  const automaton g = random_chain(5000, 10, 0.90, 0.99, 0.0, 29);
  for (auto m : {solver_method::gauss_seidel, solver_method::bicgstab}) {
    measure_options o;
    o.method = m;
    o.tolerance = 1e-10;
    const measure_result cold = measure(g, o);
    ASSERT_EQ(cold.report.status, solve_status::converged);
    std::vector<double> guess = cold.mu;
    for (std::size_t i = 0; i < guess.size(); ++i) guess[i] += (i % 2 ? 1e-6 : -1e-6);
    o.warm_start = guess;
    const measure_result warm = measure(g, o);
    EXPECT_EQ(warm.report.status, solve_status::converged);
    EXPECT_LT(warm.report.iterations, cold.report.iterations) << to_string(m);
    EXPECT_LE(max_diff(warm.mu, cold.mu), warm.report.error_bound + cold.report.error_bound);
    o.warm_start = cold.mu;
    EXPECT_LE(measure(g, o).report.iterations, 1u) << to_string(m);
  }
  measure_options o;
  std::vector<double> wrong(3, 0.0);
  o.warm_start = wrong;
  o.method = solver_method::gauss_seidel;
  EXPECT_EQ(message_of<model_error>([&] { measure(g, o); }),
            "warm start has 3 values for 5000 states");
}

TEST(Measure, TheIterativeSolversReportEachIterationAndCanBeStopped) {
  const automaton g = random_chain(5000, 10, 0.90, 0.99, 0.0, 29);
  for (auto m : {solver_method::gauss_seidel, solver_method::bicgstab}) {
    measure_options o;
    o.method = m;
    o.tolerance = 1e-10;
    std::vector<std::size_t> seen;
    std::vector<double> estimates;
    o.on_iteration = [&](std::size_t it, double estimate) {
      seen.push_back(it);
      estimates.push_back(estimate);
    };
    const measure_result r = measure(g, o);
    ASSERT_EQ(r.report.status, solve_status::converged);
    ASSERT_GE(seen.size(), 2u) << to_string(m);
    EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end())) << to_string(m);
    EXPECT_LE(seen.back(), r.report.iterations) << to_string(m);
    EXPECT_LT(estimates.back(), estimates.front()) << to_string(m);  // it converges
    // A callback that throws stops the solve there.
    o.on_iteration = [](std::size_t it, double) {
      if (it >= 3) throw std::runtime_error("interrupted");
    };
    EXPECT_THROW(measure(g, o), std::runtime_error) << to_string(m);
  }
}

TEST(Measure, TauNearOneIsIllConditioned) {
  const double loop = 1.0 - 1e-7;
  const automaton g = make_plant({{"s", 0.5}}, {{"s", "a", "s", loop}});
  measure_options o;
  o.method = solver_method::direct;
  const measure_result r = measure(g, o);
  EXPECT_TRUE(r.report.ill_conditioned);
  EXPECT_DOUBLE_EQ(r.report.max_row_sum, loop);
  EXPECT_NEAR(r.mu[0], 0.5 / (1.0 - loop), 1e-9 * 5e6);

  // Two states, 1 − τ = 5e-7, μ = 1/(1 − τ) = 2e6 in both. Every solver flags it; direct and
  // BiCGSTAB find μ, while Gauss–Seidel contracts by only τ² per sweep and must say that it
  // did not converge, with a bound that still covers its error.
  const double t = 1.0 - 5e-7;
  const automaton h =
      make_plant({{"x", 1.0}, {"y", 1.0}}, {{"x", "a", "y", t}, {"y", "b", "x", t}});
  for (auto m : {solver_method::direct, solver_method::gauss_seidel, solver_method::bicgstab}) {
    measure_options p;
    p.method = m;
    p.tolerance = 1e-3;
    p.max_iterations = 20000;
    const measure_result s = measure(h, p);
    EXPECT_TRUE(s.report.ill_conditioned) << to_string(m);
    const double err = std::abs(s.mu[0] - 1.0 / (1.0 - t));
    EXPECT_LE(err, s.report.error_bound) << to_string(m);
    if (m == solver_method::gauss_seidel) {
      EXPECT_EQ(s.report.status, solve_status::not_converged);
      EXPECT_EQ(s.report.iterations, 20000u);
    } else {
      EXPECT_EQ(s.report.status, solve_status::converged) << to_string(m);
      EXPECT_LE(err, 1e-3) << to_string(m);
    }
  }
  const automaton fine = make_plant({{"s", 0.5}}, {{"s", "a", "s", 0.99}});
  EXPECT_FALSE(measure(fine).report.ill_conditioned);
}

// 300000 states: BiCGSTAB runs on the tiled Π. Its certificate is evaluated on the automaton's
// own transitions, so a wrong tiled product could not pass as converged.
TEST(Measure, ResultIsIndependentOfThreadCount) {
#ifdef _OPENMP
  const automaton g = random_chain(300000, 10, 0.90, 0.99, 0.0, 31);
  measure_options o;
  o.method = solver_method::bicgstab;
  o.tolerance = 1e-10;
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const measure_result one = measure(g, o);
  omp_set_num_threads(2);
  const measure_result two = measure(g, o);
  omp_set_num_threads(threads);
  EXPECT_EQ(one.report.status, solve_status::converged);
  EXPECT_LE(one.report.error_bound, 1e-10);
  EXPECT_EQ(one.report.iterations, two.report.iterations);
  EXPECT_EQ(one.mu, two.mu);
#else
  GTEST_SKIP() << "built without OpenMP";
#endif
}

// Costs of g scaled per state by a factor in [0.5, 1] (seeded), and some set to zero, as a
// policy evaluation changes them: same structure, new values.
std::vector<double> rescaled_costs(const automaton& g, std::uint64_t seed) {
  std::vector<double> c(g.costs().begin(), g.costs().end());
  const auto off = g.offsets();
  std::uint64_t h = seed * 0x9e3779b97f4a7c15ull + 1;
  auto next = [&] {
    h ^= h << 13;
    h ^= h >> 7;
    h ^= h << 17;
    return static_cast<double>(h >> 11) * 0x1.0p-53;
  };
  for (state_id s = 0; s < g.num_states(); ++s) {
    const double f = 0.5 + 0.5 * next();
    for (auto i = off[s]; i < off[s + 1]; ++i) c[i] = next() < 0.1 ? 0.0 : c[i] * f;
  }
  return c;
}

// A workspace reused on automata of one structure gives bitwise the μ and report of a fresh
// measure(), on the tiled Π (3·10^5 states, BiCGSTAB), on the CSR (BiCGSTAB and Gauss–Seidel
// below the tiles' size) and with the direct solver; a different structure is built afresh.
TEST(MeasureWorkspace, ReuseGivesBitwiseTheFreshResult) {
  struct variant {
    std::size_t n;
    solver_method method;
  };
  for (const variant v :
       {variant{300000, solver_method::bicgstab}, variant{5000, solver_method::bicgstab},
        variant{3000, solver_method::gauss_seidel}, variant{300, solver_method::direct}}) {
    SCOPED_TRACE(::testing::Message() << v.n << " states, " << to_string(v.method));
    automaton g = random_chain(v.n, 10, 0.90, 0.99, 0.0, 77);
    measure_options o;
    o.method = v.method;
    o.tolerance = 1e-10;
    measure_workspace ws;
    std::vector<double> warm;
    for (std::uint64_t round = 0; round < 3; ++round) {
      if (round > 0) {
        std::vector<double> c = rescaled_costs(g, round);
        g.swap_costs(c);
        g.set_chi(0, -0.25 * static_cast<double>(round));
      }
      o.warm_start = warm;
      const measure_result fresh = measure(g, o);
      const measure_result reused = ws.measure(g, o);
      EXPECT_EQ(ws.refreshes(), round);
      EXPECT_EQ(reused.report.status, solve_status::converged);
      EXPECT_EQ(fresh.mu, reused.mu);
      EXPECT_EQ(fresh.report.iterations, reused.report.iterations);
      EXPECT_EQ(fresh.report.error_bound, reused.report.error_bound);
      EXPECT_EQ(fresh.report.max_row_sum, reused.report.max_row_sum);
      warm = reused.mu;
    }
    // Another structure (other targets): built afresh, still the fresh result.
    const automaton h = random_chain(v.n, 10, 0.90, 0.99, 0.0, 78);
    o.warm_start = {};
    const measure_result fresh = measure(h, o);
    const measure_result reused = ws.measure(h, o);
    EXPECT_EQ(ws.refreshes(), 2u);
    EXPECT_EQ(fresh.mu, reused.mu);
    // And back: the held Π is h's now, so g is built again.
    EXPECT_EQ(ws.measure(g, o).mu, measure(g, o).mu);
    EXPECT_EQ(ws.refreshes(), 2u);
  }
}

// Invalid costs found while rewriting Π in place throw the error a fresh build throws, and the
// workspace stays usable.
TEST(MeasureWorkspace, InvalidCostsOnRefreshThrowTheFirstOffender) {
  for (std::size_t n : {300000u, 5000u}) {
    automaton g = random_chain(n, 10, 0.90, 0.99, 0.0, 5);
    measure_options o;
    o.method = solver_method::bicgstab;
    o.tolerance = 1e-9;
    measure_workspace ws;
    ws.measure(g, o);
    std::vector<double> good(g.costs().begin(), g.costs().end());
    std::vector<double> bad = good;
    bad[g.offsets()[n / 2]] = 1.5;
    g.swap_costs(bad);
    std::string fresh_error, reused_error;
    try {
      measure(g, o);
    } catch (const model_error& e) {
      fresh_error = e.what();
    }
    try {
      ws.measure(g, o);
    } catch (const model_error& e) {
      reused_error = e.what();
    }
    EXPECT_FALSE(fresh_error.empty());
    EXPECT_EQ(fresh_error, reused_error);
    g.swap_costs(bad);  // the good costs back
    EXPECT_EQ(ws.measure(g, o).mu, measure(g, o).mu);
  }
}

TEST(Costs, TotalCostsAndValidPlant) {
  const automaton g = three_state_machine();
  EXPECT_NO_THROW(validate_costs(g));
  const auto t = total_costs(g);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t[0], 0.5);
  EXPECT_DOUBLE_EQ(t[1], 0.5);
  EXPECT_DOUBLE_EQ(t[2], 0.6);
}

TEST(Costs, SumNotBelowOneNamesStateAndSum) {
  const automaton g =
      make_plant({{"idle", 0.2}, {"busy", 0.0}, {"down", -1.0}}, {{"idle", "a", "busy", 0.5},
                                                                  {"busy", "b", "idle", 0.5},
                                                                  {"busy", "f", "down", 0.55},
                                                                  {"down", "r", "idle", 0.6}});
  const std::string want = "state 'busy': event costs sum to 1.05, must be below 1";
  EXPECT_EQ(message_of<model_error>([&] { validate_costs(g); }), want);
  EXPECT_EQ(message_of<model_error>([&] { measure(g); }), want);
  EXPECT_EQ(message_of<model_error>([&] { monte_carlo_measure(g, 0, 10, 1); }), want);
  const automaton one =
      make_plant({{"s", 0.0}, {"t", 0.0}}, {{"s", "a", "t", 0.5}, {"s", "b", "s", 0.5}});
  EXPECT_EQ(message_of<model_error>([&] { validate_costs(one); }),
            "state 's': event costs sum to 1, must be below 1");
}

TEST(Costs, BadSingleCostsNameStateAndEvent) {
  auto plant = [](double cost) {
    return make_plant({{"idle", 0.2}, {"busy", 0.0}},
                      {{"idle", "a", "busy", cost}, {"busy", "b", "idle", 0.4}});
  };
  EXPECT_EQ(message_of<model_error>([&] { validate_costs(plant(-0.1)); }),
            "state 'idle', event 'a': cost -0.1 is negative");
  EXPECT_EQ(message_of<model_error>([&] { measure(plant(-0.1)); }),
            "state 'idle', event 'a': cost -0.1 is negative");
  EXPECT_EQ(message_of<model_error>([&] { validate_costs(plant(1.0)); }),
            "state 'idle', event 'a': cost 1 is not below 1");
  EXPECT_EQ(message_of<model_error>(
                [&] { validate_costs(plant(std::numeric_limits<double>::quiet_NaN())); }),
            "state 'idle', event 'a': cost nan is not finite");
  EXPECT_EQ(
      message_of<model_error>([&] { measure(plant(std::numeric_limits<double>::infinity())); }),
      "state 'idle', event 'a': cost inf is not finite");
}

TEST(Costs, FirstOffenderInStateOrderEvenWhenBuiltInParallel) {
  automaton g = random_chain(200000, 10, 0.9, 0.99, 0.0, 37);
  g.set_cost(g.offsets()[150000] + 3, -0.5);
  g.set_cost(g.offsets()[170000] + 1, 2.0);
  EXPECT_EQ(message_of<model_error>([&] { measure(g); }),
            "state '150000', event 'e3': cost -0.5 is negative");
}

TEST(Costs, MissingCostsAreAnError) {
  auto events = std::make_shared<event_table>();
  const event_id a = events->add("a");
  automaton_builder b(events, "plant");
  const state_id s = b.add_state("s", 1.0);
  b.add_transition(s, a, s);
  const automaton g = std::move(b).build();
  const std::string want =
      "automaton 'plant' has no event costs: the measure needs a cost on every transition";
  EXPECT_EQ(message_of<model_error>([&] { validate_costs(g); }), want);
  EXPECT_EQ(message_of<model_error>([&] { measure(g); }), want);
  EXPECT_EQ(message_of<model_error>([&] { total_costs(g); }), want);
}

TEST(Measure, NegativeToleranceIsRejected) {
  measure_options o;
  o.tolerance = -1.0;
  EXPECT_THROW(measure(three_state_machine(), o), model_error);
}

TEST(SolverNames, RoundTripAndHints) {
  for (auto m : {solver_method::automatic, solver_method::direct, solver_method::gauss_seidel,
                 solver_method::bicgstab})
    EXPECT_EQ(parse_solver_method(to_string(m)), m);
  EXPECT_EQ(to_string(solver_method::gauss_seidel), "gauss-seidel");
  EXPECT_EQ(message_of<model_error>([] { parse_solver_method("gauss_seidel"); }),
            "unknown solver method 'gauss_seidel' (did you mean 'gauss-seidel'?); use "
            "automatic, direct, gauss-seidel or bicgstab");
  EXPECT_EQ(to_string(solve_status::not_converged), "not-converged");
}

TEST(MonteCarlo, ThreeStateMachineWithinFourStandardErrors) {
  const automaton g = three_state_machine();
  for (state_id s = 0; s < 3; ++s) {
    const monte_carlo_result r = monte_carlo_measure(g, s, 200000, 1000 + s);
    EXPECT_EQ(r.runs, 200000u);
    EXPECT_GT(r.standard_error, 0.0);
    EXPECT_LT(r.standard_error, 0.01);
    EXPECT_NEAR(r.mean, three_state_mu[s], 4 * r.standard_error) << g.state_name(s);
  }
}

TEST(MonteCarlo, RandomPlantsWithinFourStandardErrors) {
  int checked = 0;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    const automaton g = random_plant(10, 4, 2, 0.7, seed);
    const measure_result d = measure(g);
    for (state_id s : {state_id{0}, state_id{5}}) {
      const monte_carlo_result r = monte_carlo_measure(g, s, 50000, seed * 7 + s);
      EXPECT_NEAR(r.mean, d.mu[s], 4 * r.standard_error) << "seed " << seed << " state " << s;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 16);
}

TEST(MonteCarlo, DeterministicPerSeedAndChecksArguments) {
  const automaton g = counterexample();
  const auto a = monte_carlo_measure(g, 0, 5000, 42);
  const auto b = monte_carlo_measure(g, 0, 5000, 42);
  const auto c = monte_carlo_measure(g, 0, 5000, 43);
  EXPECT_EQ(a.mean, b.mean);
  EXPECT_EQ(a.standard_error, b.standard_error);
  EXPECT_NE(a.mean, c.mean);
  // A state without transitions ends every walk at once: exactly χ, no spread.
  const auto dead = monte_carlo_measure(loop_and_dead_end(), 2, 100, 1);
  EXPECT_EQ(dead.mean, -1.0);
  EXPECT_EQ(dead.standard_error, 0.0);
  EXPECT_EQ(message_of<model_error>([&] { monte_carlo_measure(g, 4, 10, 1); }),
            "Monte Carlo start state 4 does not exist (4 states)");
  EXPECT_THROW(monte_carlo_measure(g, 0, 0, 1), model_error);
}
