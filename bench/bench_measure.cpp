// The measure solvers on random chains (bench/README.md, "measure"): 10^6 and 10^7 states,
// 10 distinct random successors per state, total cost uniform in [0.90, 0.99], χ uniform in
// [0, 1], solved to a certified error of 1e-10.
//
// Counters: build_s = checking costs and building Π, solve_s = the solver alone, total_s =
// the whole measure() call (the benchmark's time), iters = solver iterations, bound = the
// certified error bound, peak_MB = VmHWM since the chain was generated (the chain itself
// included), gen_s = generating the chain (not timed).
#include <benchmark/benchmark.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "musel/generate/generate.hpp"
#include "musel/measure/measure.hpp"

namespace {

using namespace musel;
constexpr double tolerance = 1e-10;

double peak_mb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0.0;
}

// Writing 5 to clear_refs resets VmHWM to the current resident size (Linux ≥ 4.0).
void reset_peak() {
  std::ofstream("/proc/self/clear_refs") << "5";
}

struct cached_chain {
  std::size_t n = 0;
  std::unique_ptr<automaton> g;
  double gen_seconds = 0.0;
};

cached_chain& chain(std::size_t n) {
  static cached_chain c;
  if (c.n != n) {
    c.g.reset();  // free the previous size before generating the next
    const auto t0 = std::chrono::steady_clock::now();
    c.g = std::make_unique<automaton>(random_chain(n, 10, 0.90, 0.99, 0.0, 2024));
    c.gen_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    c.n = n;
  }
  return c;
}

void report(benchmark::State& state, const measure_result& r, const cached_chain& c) {
  state.counters["build_s"] = r.report.setup_seconds;
  state.counters["solve_s"] = r.report.seconds - r.report.setup_seconds;
  state.counters["total_s"] = r.report.seconds;
  state.counters["iters"] = static_cast<double>(r.report.iterations);
  state.counters["bound"] = r.report.error_bound;
  state.counters["peak_MB"] = peak_mb();
  state.counters["gen_s"] = c.gen_seconds;
  const bool ok = r.report.status == solve_status::converged && r.report.error_bound <= tolerance;
  state.SetLabel(to_string(r.report.method) + (ok ? " certified" : " NOT CERTIFIED"));
}

// musel's measure() with the given method (range(1): solver_method as an integer).
void BM_measure(benchmark::State& state) {
  const auto& c = chain(static_cast<std::size_t>(state.range(0)));
  measure_options o;
  o.method = static_cast<solver_method>(state.range(1));
  o.tolerance = tolerance;
  reset_peak();
  measure_result r;
  for (auto _ : state) {
    r = measure(*c.g, o);
    benchmark::DoNotOptimize(r.mu.data());
    state.SetIterationTime(r.report.seconds);
  }
  report(state, r, c);
}

// Baseline: Eigen::BiCGSTAB (diagonal preconditioner) on an Eigen row-major I − Π. Eigen stops
// on its recursive 2-norm residual, so ‖r‖2 ≤ tol·(1 − τ) is asked for, which implies the
// certified bound; musel then certifies the answer (a warm-started call that needs 0 steps).
// build_s is the Eigen matrix assembly, solve_s Eigen's solve, bound musel's certificate.
void BM_eigen_bicgstab(benchmark::State& state) {
  const auto& c = chain(static_cast<std::size_t>(state.range(0)));
  const automaton& g = *c.g;
  const auto n = static_cast<Eigen::Index>(g.num_states());
  reset_peak();
  double build = 0.0, solve = 0.0;
  Eigen::VectorXd x;
  long iterations = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    using matrix = Eigen::SparseMatrix<double, Eigen::RowMajor>;
    matrix a(n, n);
    double tau = 0.0;
    {
      std::vector<Eigen::Triplet<double>> t;
      t.reserve(g.num_states() + g.num_transitions());
      for (state_id s = 0; s < g.num_states(); ++s) {
        t.emplace_back(s, s, 1.0);
        double total = 0.0;
        for (std::size_t i = g.offsets()[s]; i < g.offsets()[s + 1]; ++i) {
          t.emplace_back(s, g.transitions()[i].target, -g.costs()[i]);
          total += g.costs()[i];
        }
        tau = std::max(tau, total);
      }
      a.setFromTriplets(t.begin(), t.end());  // sums duplicates: 1 − Π[s][s] on loops
      state.counters["tau"] = tau;
    }
    const auto t1 = std::chrono::steady_clock::now();
    Eigen::Map<const Eigen::VectorXd> b(g.chi().data(), n);
    Eigen::BiCGSTAB<matrix> solver;
    solver.setTolerance(tolerance * (1.0 - tau) / b.norm());
    solver.setMaxIterations(1000);
    solver.compute(a);
    x = solver.solveWithGuess(b, b);
    iterations = solver.iterations();
    const auto t2 = std::chrono::steady_clock::now();
    build = std::chrono::duration<double>(t1 - t0).count();
    solve = std::chrono::duration<double>(t2 - t1).count();
    state.SetIterationTime(build + solve);
  }
  measure_options o;
  o.method = solver_method::bicgstab;
  o.tolerance = tolerance;
  o.warm_start = std::span<const double>(x.data(), static_cast<std::size_t>(x.size()));
  const measure_result check = measure(g, o);
  state.counters["build_s"] = build;
  state.counters["solve_s"] = solve;
  state.counters["total_s"] = build + solve;
  state.counters["iters"] = static_cast<double>(iterations);
  state.counters["bound"] = check.report.error_bound;
  state.counters["peak_MB"] = peak_mb();
  state.counters["gen_s"] = c.gen_seconds;
  state.SetLabel(check.report.iterations == 0 && check.report.error_bound <= tolerance
                     ? "eigen certified"
                     : "eigen NOT CERTIFIED as returned");
}

// Sparse LU against BiCGSTAB on small random chains: why automatic stops using direct at
// direct_limit = 500 states (LU fill on a random graph grows like n², its time like n³).
void BM_small(benchmark::State& state) {
  const auto& c = chain(static_cast<std::size_t>(state.range(0)));
  measure_options o;
  o.method = static_cast<solver_method>(state.range(1));
  o.tolerance = tolerance;
  measure_result r;
  for (auto _ : state) {
    r = measure(*c.g, o);
    benchmark::DoNotOptimize(r.mu.data());
    state.SetIterationTime(r.report.seconds);
  }
  state.counters["iters"] = static_cast<double>(r.report.iterations);
  state.counters["bound"] = r.report.error_bound;
  state.SetLabel(to_string(r.report.method));
}

// A measure_workspace re-solving the chain after its costs changed (each state's costs scaled
// by a factor in [0.9, 1], as a policy change does), warm-started from the previous μ: build_s
// is rewriting Π's values in place, against building it in BM_measure. The chain's own costs
// are restored afterwards.
void BM_workspace(benchmark::State& state) {
  const auto& c = chain(static_cast<std::size_t>(state.range(0)));
  automaton& g = *c.g;
  measure_options o;
  o.tolerance = tolerance;
  measure_workspace ws;
  const measure_result first = ws.measure(g, o);
  std::vector<double> costs(g.costs().begin(), g.costs().end());
  const auto off = g.offsets();
  for (state_id s = 0; s < g.num_states(); ++s) {
    const double f = 0.9 + 0.1 * static_cast<double>((s * 2654435761u) % 1000) / 1000.0;
    for (auto i = off[s]; i < off[s + 1]; ++i) costs[i] *= f;
  }
  g.swap_costs(costs);
  o.warm_start = first.mu;
  reset_peak();
  measure_result r;
  for (auto _ : state) {
    r = ws.measure(g, o);
    benchmark::DoNotOptimize(r.mu.data());
    state.SetIterationTime(r.report.seconds);
  }
  g.swap_costs(costs);
  report(state, r, c);
  state.counters["refreshes"] = static_cast<double>(ws.refreshes());
}

constexpr auto automatic = static_cast<long>(solver_method::automatic);
constexpr auto direct = static_cast<long>(solver_method::direct);
constexpr auto gauss_seidel = static_cast<long>(solver_method::gauss_seidel);
constexpr auto bicgstab = static_cast<long>(solver_method::bicgstab);

}  // namespace

// The machine is shared with other builds, so each case runs several times, once per
// repetition, and the minimum (the least disturbed run) is reported beside mean and median.
double minimum(const std::vector<double>& v) {
  return *std::min_element(v.begin(), v.end());
}

// The 10^6 runs come first so that their peak memory is measured before any 10^7 allocation.
BENCHMARK(BM_measure)
    ->Args({1'000'000, automatic})
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1)
    ->Repetitions(9)
    ->ComputeStatistics("min", minimum);
// A smaller chain (still on the tiled product), for callgrind and for a quick look.
BENCHMARK(BM_measure)
    ->Args({300'000, automatic})
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1)
    ->Repetitions(5)
    ->ComputeStatistics("min", minimum);
BENCHMARK(BM_workspace)
    ->Arg(1'000'000)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1)
    ->Repetitions(5)
    ->ComputeStatistics("min", minimum);
BENCHMARK(BM_measure)
    ->Args({1'000'000, gauss_seidel})
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1)
    ->Repetitions(3)
    ->ComputeStatistics("min", minimum);
BENCHMARK(BM_eigen_bicgstab)
    ->Arg(1'000'000)
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1)
    ->Repetitions(3)
    ->ComputeStatistics("min", minimum);
BENCHMARK(BM_small)
    ->ArgsProduct({{500, 1000, 2000, 4000}, {direct, bicgstab}})
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1)
    ->Repetitions(3)
    ->ComputeStatistics("min", minimum);
BENCHMARK(BM_measure)
    ->Args({10'000'000, automatic})
    ->Unit(benchmark::kMillisecond)
    ->UseManualTime()
    ->Iterations(1)
    ->Repetitions(5)
    ->ComputeStatistics("min", minimum);

BENCHMARK_MAIN();
