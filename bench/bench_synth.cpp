// Synthesis on random chains (bench/README.md, "synthesis"): the chain family of the measure
// benchmark (random_chain: 10 distinct random successors per state, total cost uniform in
// [0.90, 0.99], χ uniform in [0, 1]) with χ shifted to [−1, 1] so that disabling pays, and the
// first half of every state's events controllable. 10^5 and 10^6 states, both conventions,
// rule optimal; each policy evaluation is warm-started from the previous μ.
//
// Counters: evals = policy evaluations (k = 0 included), per_eval_s = mean wall time of one
// evaluation, per_improve_s = mean wall time of one improvement step (one pass over the
// transitions), solver_iters = solver iterations summed over all evaluations, first_iters =
// those of the cold first solve, mu0 = μ at the initial state, certificate = the largest
// one-step improvement left, changed1 = states changed by the first improvement.
//
// BM_robot_resynthesis (bench/README.md, "re-synthesis of the robot"): run from the repository
// root (it reads examples/robot/plant.yaml and costs.csv). The DCM holds the optimum for costs
// that differ from the shipped ones by a factor uniform in [1 − spread, 1 + spread] per
// transition (each state's costs renormalised to its total), the costs then move to the shipped
// ones, and synthesize() runs again: warm-started from the held optimum (warm = 1) or from the
// plant (warm = 0). Counters: evals = policy evaluations, mu0, certificate, same = 1 when the
// warm and the cold result have the same policy.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>

#include "musel/generate/generate.hpp"
#include "musel/io/model_file.hpp"
#include "musel/synth/synthesize.hpp"

namespace {

using namespace musel;

struct cached_chain {
  std::size_t n = 0;
  std::unique_ptr<automaton> g;
};

const automaton& chain(std::size_t n) {
  static cached_chain c;
  if (c.n != n) {
    c.g.reset();
    c.g = std::make_unique<automaton>(random_chain(n, 10, 0.90, 0.99, 0.5, 2024));
    for (state_id s = 0; s < n; ++s) c.g->set_chi(s, 2.0 * c.g->chi(s) - 1.0);
    c.n = n;
  }
  return *c.g;
}

void BM_synthesize(benchmark::State& state) {
  const automaton& g = chain(static_cast<std::size_t>(state.range(0)));
  synthesis_options o;
  o.rule = synthesis_rule::optimal;
  o.conv = state.range(1) == 0 ? convention::redistribute : convention::selfloop;
  // MUSEL_INEXACT_RATIO=0 gives exact policy iteration (every evaluation to the full tolerance),
  // for before/after comparisons.
  if (const char* ratio = std::getenv("MUSEL_INEXACT_RATIO")) o.inexact_ratio = std::atof(ratio);
  synthesis_result r;
  for (auto _ : state) {
    r = synthesize(g, o);
    benchmark::DoNotOptimize(r.mu.data());
  }
  // One line per policy evaluation on stderr, for the per-iteration table of bench/README.md.
  for (const auto& it : r.iterations)
    std::fprintf(stderr,
                 "  n=%lld %s k=%zu mu0=%.12g changed=%zu largest_change=%.3g solver_iters=%zu "
                 "bound=%.2g solve_s=%.3f improve_s=%.3f\n",
                 static_cast<long long>(state.range(0)), to_string(o.conv).c_str(), it.k,
                 it.mu_initial, it.changed, it.largest_change, it.solver_iterations, it.error_bound,
                 it.solve_seconds, it.improve_seconds);
  double solve = 0, improve = 0, iters = 0;
  for (const auto& it : r.iterations) {
    solve += it.solve_seconds;
    improve += it.improve_seconds;
    iters += static_cast<double>(it.solver_iterations);
  }
  const auto evals = static_cast<double>(r.iterations.size());
  state.counters["evals"] = evals;
  state.counters["per_eval_s"] = solve / evals;
  state.counters["per_improve_s"] = evals > 1 ? improve / (evals - 1) : 0.0;
  state.counters["solver_iters"] = iters;
  state.counters["first_iters"] = static_cast<double>(r.iterations[0].solver_iterations);
  state.counters["changed1"] = evals > 1 ? static_cast<double>(r.iterations[1].changed) : 0.0;
  state.counters["mu0"] = r.mu[g.initial()];
  state.counters["certificate"] = r.certificate;
  state.SetLabel(to_string(o.conv) + (r.converged && r.certificate <= o.tolerance
                                          ? " converged, certified"
                                          : " NOT CERTIFIED"));
}

const automaton& robot() {
  static const automaton g = [] {
    automaton r = build_plant(read_model("examples/robot/plant.yaml"));
    apply_costs(r, read_costs_csv("examples/robot/costs.csv"));
    return r;
  }();
  return g;
}

automaton perturbed(const automaton& g, double spread, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<double> c(g.costs().begin(), g.costs().end());
  const auto off = g.offsets();
  for (state_id s = 0; s < g.num_states(); ++s) {
    double before = 0, after = 0;
    for (auto i = off[s]; i < off[s + 1]; ++i) {
      before += c[i];
      c[i] *= 1.0 + spread * (2.0 * (static_cast<double>(rng() >> 11) * 0x1.0p-53) - 1.0);
      after += c[i];
    }
    if (after > 0)
      for (auto i = off[s]; i < off[s + 1]; ++i) c[i] *= before / after;
  }
  automaton h = g;
  h.set_costs(std::move(c));
  return h;
}

void BM_robot_resynthesis(benchmark::State& state) {
  const automaton& g = robot();
  const double spread = static_cast<double>(state.range(0)) / 100.0;
  const bool warm = state.range(1) != 0;
  synthesis_options o;
  o.conv = state.range(2) == 0 ? convention::redistribute : convention::selfloop;
  const synthesis_result held = synthesize(perturbed(g, spread, 2004), o);
  const synthesis_result cold = synthesize(g, o);
  if (warm) o.initial_policy = held.policy;
  synthesis_result r;
  for (auto _ : state) {
    r = synthesize(g, o);
    benchmark::DoNotOptimize(r.mu.data());
  }
  state.counters["evals"] = static_cast<double>(r.iterations.size());
  state.counters["mu0"] = r.mu[g.initial()];
  state.counters["certificate"] = r.certificate;
  state.counters["same"] = r.policy == cold.policy ? 1.0 : 0.0;
  state.counters["states"] = static_cast<double>(g.num_states());
  state.SetLabel(to_string(o.conv) + (warm ? " warm" : " cold") +
                 (r.converged && r.certificate <= o.tolerance ? " certified" : " NOT CERTIFIED"));
}

}  // namespace

BENCHMARK(BM_robot_resynthesis)
    ->ArgsProduct({{5, 20}, {0, 1}, {0, 1}})
    ->ArgNames({"spread_pct", "warm", "selfloop"})
    ->Unit(benchmark::kMicrosecond);

BENCHMARK(BM_synthesize)
    ->ArgsProduct({{100'000, 1'000'000}, {0, 1}})
    ->ArgNames({"n", "selfloop"})
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->UseRealTime();

// 10^7 states (10^8 transitions): several GB and minutes, so it runs only with
// MUSEL_BENCH_LARGE=1 (e.g. MUSEL_BENCH_LARGE=1 bench_synth --benchmark_filter=large).
void BM_synthesize_large(benchmark::State& state) {
  if (!std::getenv("MUSEL_BENCH_LARGE")) {
    state.SkipWithError("set MUSEL_BENCH_LARGE=1 to run the 10^7-state synthesis");
    for (auto _ : state) {
    }
    return;
  }
  BM_synthesize(state);
}
BENCHMARK(BM_synthesize_large)
    ->Args({10'000'000, 0})
    ->ArgNames({"n", "selfloop"})
    ->Unit(benchmark::kSecond)
    ->Iterations(1)
    ->UseRealTime();

BENCHMARK_MAIN();
