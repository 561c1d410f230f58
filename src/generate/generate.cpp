#include "musel/generate/generate.hpp"

#include <fmt/format.h>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <unordered_set>

#include "musel/error.hpp"
#include "util/random.hpp"

namespace musel {

namespace {

using detail::uniform01;  // portable, so a seed gives the same automaton everywhere

// Uniform in [0, bound) for bound ≤ 2^32, without modulo bias (Lemire's multiply-and-reject
// on the top 32 bits of the generator's output).
std::uint32_t below(std::mt19937_64& rng, std::uint64_t bound) {
  std::uint64_t m = (rng() >> 32) * bound;
  auto low = static_cast<std::uint32_t>(m);
  if (low < bound) {
    const auto threshold = static_cast<std::uint32_t>((std::uint64_t{1} << 32) % bound);
    while (low < threshold) {
      m = (rng() >> 32) * bound;
      low = static_cast<std::uint32_t>(m);
    }
  }
  return static_cast<std::uint32_t>(m >> 32);
}

// Splits `total` into costs.size() random positive parts whose floating-point sum stays
// below 1 (the proportions are uniform in (0, 1], normalised).
void split_total(std::mt19937_64& rng, double total, std::span<double> costs) {
  if (costs.empty()) return;
  double weight_sum = 0.0;
  for (double& c : costs) {
    c = 1.0 - uniform01(rng);
    weight_sum += c;
  }
  double sum = 0.0;
  for (double& c : costs) {
    c = total * (c / weight_sum);
    sum += c;
  }
  // Rounding can lift a total just below 1 onto 1; shrink until the sum is valid again.
  while (sum >= 1.0) {
    sum = 0.0;
    for (double& c : costs) {
      c = std::nextafter(c, 0.0);
      sum += c;
    }
  }
}

void check_cost_range(double lo, double hi) {
  if (!(lo >= 0.0 && lo <= hi && hi < 1.0))
    throw model_error(
        fmt::format("total cost range [{}, {}] must satisfy 0 <= lo <= hi < 1", lo, hi));
}

}  // namespace

automaton random_chain(std::size_t n, std::size_t successors, double total_cost_lo,
                       double total_cost_hi, double controllable_fraction, std::uint64_t seed) {
  check_cost_range(total_cost_lo, total_cost_hi);
  if (!(controllable_fraction >= 0.0 && controllable_fraction <= 1.0))
    throw model_error(
        fmt::format("controllable fraction {} is outside [0, 1]", controllable_fraction));
  if (n >= no_state) throw model_error(fmt::format("{} states is too many", n));
  const std::size_t k = std::min(successors, n);

  auto events = std::make_shared<event_table>();
  const auto num_controllable =
      static_cast<std::size_t>(std::llround(controllable_fraction * static_cast<double>(k)));
  for (std::size_t e = 0; e < k; ++e) events->add(fmt::format("e{}", e), e < num_controllable);

  std::mt19937_64 rng(seed);
  automaton::parts p;
  p.name = "random_chain";
  p.events = events;
  p.alphabet.assign(k, 1);
  p.offsets.resize(n + 1);
  p.transitions.resize(n * k);
  p.costs.resize(n * k);
  p.chi.resize(n);
  p.marked.resize(n);
  p.initial = n > 0 ? 0 : no_state;

  // Distinct successors: rejection against the few already drawn when they are sparse in
  // [0, n), a partial Fisher-Yates shuffle when they are not.
  const bool shuffle = n <= 4 * k;
  std::vector<state_id> perm;
  if (shuffle) {
    perm.resize(n);
    std::iota(perm.begin(), perm.end(), state_id{0});
  }
  std::unordered_set<state_id> seen;
  std::vector<state_id> picked(k);
  for (std::size_t s = 0; s < n; ++s) {
    p.offsets[s] = s * k;
    if (shuffle) {
      for (std::size_t i = 0; i < k; ++i) {
        std::swap(perm[i], perm[i + below(rng, n - i)]);
        picked[i] = perm[i];
      }
    } else if (k <= 64) {
      for (std::size_t i = 0; i < k; ++i) {
        state_id t;
        do {
          t = static_cast<state_id>(below(rng, n));
        } while (std::find(picked.begin(), picked.begin() + static_cast<std::ptrdiff_t>(i), t) !=
                 picked.begin() + static_cast<std::ptrdiff_t>(i));
        picked[i] = t;
      }
    } else {
      seen.clear();
      for (std::size_t i = 0; i < k; ++i) {
        state_id t;
        do {
          t = static_cast<state_id>(below(rng, n));
        } while (!seen.insert(t).second);
        picked[i] = t;
      }
    }
    for (std::size_t i = 0; i < k; ++i)
      p.transitions[s * k + i] = {static_cast<event_id>(i), picked[i]};
    const double total = total_cost_lo + (total_cost_hi - total_cost_lo) * uniform01(rng);
    split_total(rng, total, std::span<double>(p.costs.data() + s * k, k));
    p.chi[s] = uniform01(rng);
    p.marked[s] = p.chi[s] != 0.0;
  }
  p.offsets[n] = n * k;
  return automaton::from_parts(std::move(p));
}

automaton random_synthesis_plant(std::size_t n, std::size_t successors, double total_cost_lo,
                                 double total_cost_hi, double controllable_fraction,
                                 std::uint64_t seed) {
  automaton g =
      random_chain(n, successors, total_cost_lo, total_cost_hi, controllable_fraction, seed);
  for (state_id s = 0; s < n; ++s) g.set_chi(s, 2.0 * g.chi(s) - 1.0);
  g.set_name("random_synthesis_plant");
  return g;
}

automaton random_plant(std::size_t states, std::size_t events, std::size_t controllable,
                       double density, std::uint64_t seed) {
  if (controllable > events)
    throw model_error(
        fmt::format("{} controllable events asked for among {} events", controllable, events));
  if (!(density >= 0.0 && density <= 1.0))
    throw model_error(fmt::format("density {} is outside [0, 1]", density));
  if (states >= no_state) throw model_error(fmt::format("{} states is too many", states));

  auto table = std::make_shared<event_table>();
  for (std::size_t e = 0; e < events; ++e) {
    const bool c = e < controllable;
    table->add(c ? fmt::format("c{}", e) : fmt::format("u{}", e - controllable), c);
  }

  std::mt19937_64 rng(seed);
  automaton::parts p;
  p.name = "random_plant";
  p.events = table;
  p.alphabet.assign(events, 1);
  p.offsets.assign(states + 1, 0);
  p.chi.resize(states);
  p.marked.resize(states);
  p.names.resize(states);
  p.initial = states > 0 ? 0 : no_state;
  for (std::size_t s = 0; s < states; ++s) {
    p.names[s] = fmt::format("q{}", s);
    for (std::size_t e = 0; e < events; ++e) {
      if (uniform01(rng) < density)
        p.transitions.push_back(
            {static_cast<event_id>(e), static_cast<state_id>(below(rng, states))});
    }
    p.offsets[s + 1] = p.transitions.size();
    p.costs.resize(p.transitions.size());
    const std::size_t degree = p.offsets[s + 1] - p.offsets[s];
    const double total = 0.5 + 0.45 * uniform01(rng);
    split_total(rng, total, std::span<double>(p.costs.data() + p.offsets[s], degree));
    p.chi[s] = uniform01(rng) < 0.25 ? 0.0 : 2.0 * uniform01(rng) - 1.0;
    p.marked[s] = p.chi[s] != 0.0;
  }
  return automaton::from_parts(std::move(p));
}

}  // namespace musel
