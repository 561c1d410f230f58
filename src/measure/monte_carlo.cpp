#include <fmt/format.h>
#include <algorithm>
#include <cmath>
#include <random>

#include "musel/error.hpp"
#include "musel/measure/measure.hpp"
#include "util/random.hpp"

namespace musel {

monte_carlo_result monte_carlo_measure(const automaton& g, state_id start, std::size_t runs,
                                       std::uint64_t seed) {
  if (start >= g.num_states())
    throw model_error(fmt::format("Monte Carlo start state {} does not exist ({} states)", start,
                                  g.num_states()));
  if (runs == 0) throw model_error("Monte Carlo needs at least one run");
  validate_costs(g);
  const auto offsets = g.offsets();
  const auto trans = g.transitions();
  const auto costs = g.costs();
  const auto chi = g.chi();

  // A walk outlives L steps with probability at most τ^L; at 40/(1−τ) steps that is below
  // e^-40, so the cap only guards against a τ so close to 1 that walks never end in practice.
  double tau = 0.0;
  for (double t : total_costs(g)) tau = std::max(tau, t);
  const double cap_real = std::clamp(40.0 / (1.0 - tau), 1e4, 1e9);
  const auto cap = static_cast<std::size_t>(cap_real);

  std::mt19937_64 rng(seed);
  // One uniform u per step decides both: the transitions own [0, T(q)) in CSR order, in
  // proportion to their costs, and u ≥ T(q) (probability θ(q)) ends the walk.
  double mean = 0.0, m2 = 0.0;
  for (std::size_t run = 1; run <= runs; ++run) {
    state_id q = start;
    double sum = 0.0;
    for (std::size_t step = 0; step < cap; ++step) {
      sum += chi[q];
      const double u = detail::uniform01(rng);
      double acc = 0.0;
      state_id next = no_state;
      for (std::uint64_t i = offsets[q]; i < offsets[q + 1]; ++i) {
        acc += costs[i];
        if (u < acc) {
          next = trans[i].target;
          break;
        }
      }
      if (next == no_state) break;
      q = next;
    }
    // Welford's update keeps the variance accurate over millions of runs.
    const double d = sum - mean;
    mean += d / static_cast<double>(run);
    m2 += d * (sum - mean);
  }
  monte_carlo_result out;
  out.mean = mean;
  out.runs = runs;
  out.standard_error =
      runs > 1 ? std::sqrt(m2 / static_cast<double>(runs - 1) / static_cast<double>(runs)) : 0.0;
  return out;
}

}  // namespace musel
