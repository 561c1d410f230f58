// Walks of the chain a costed plant defines (traces to test the identification on).
#include "musel/identify/traces.hpp"

#include <fmt/format.h>

#include <random>

#include "musel/error.hpp"
#include "musel/measure/measure.hpp"
#include "util/random.hpp"

namespace musel {

std::vector<mission_trace> sample_walks(const automaton& g, std::size_t walks, std::uint64_t seed,
                                        std::size_t max_length) {
  validate_costs(g);
  if (g.initial() == no_state) throw model_error("sample_walks: the plant has no initial state");
  std::mt19937_64 rng(seed);
  std::vector<mission_trace> out;
  out.reserve(walks);
  for (std::size_t w = 0; w < walks; ++w) {
    mission_trace m;
    m.line = static_cast<int>(w + 1);
    state_id q = g.initial();
    while (m.events.size() < max_length) {
      const double u = detail::uniform01(rng);
      double acc = 0.0;
      std::size_t chosen = automaton::npos;
      const std::size_t first = g.offsets()[q];
      for (std::size_t t = first; t < g.offsets()[q + 1]; ++t) {
        acc += g.costs()[t];
        if (u < acc) {
          chosen = t;
          break;
        }
      }
      if (chosen == automaton::npos) break;  // θ(q): the walk leaves the model
      const transition& tr = g.transitions()[chosen];
      m.events.push_back(g.events().name(tr.event));
      q = tr.target;
    }
    out.push_back(std::move(m));
  }
  return out;
}

}  // namespace musel
