#pragma once
/// Event traces: the missions identify() learns from, each a list of event names (read and
/// written by musel/io/traces.hpp), and walks of a costed plant's chain to test it on.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"

namespace musel {

/// One line of a trace file: its events by name, and where it was.
struct mission_trace {
  std::vector<std::string> events;
  int line = 0;  ///< 1-based line number in the file
};

/// Walks of the chain that g's event costs define, by the probabilistic reading of the
/// measure (docs/theory.md §2): from the initial state, event σ with probability π̃(q, σ), the
/// walk ends with probability θ(q) = 1 − T(q), or after max_length events. One walk per
/// trace; replay them with identify_options::restart_each_line. Throws model_error for
/// invalid costs or a plant without initial state.
std::vector<mission_trace> sample_walks(const automaton& g, std::size_t walks, std::uint64_t seed,
                                        std::size_t max_length = 100000);

}  // namespace musel
