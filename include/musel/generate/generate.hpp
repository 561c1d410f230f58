#pragma once
/// Seeded random automata for tests and benchmarks. The same arguments and seed give the same
/// automaton on every platform (the generators use std::mt19937_64 with their own
/// integer-to-real and range conversions, not the implementation-defined std distributions).
#include <cstddef>
#include <cstdint>

#include "musel/automaton/automaton.hpp"

namespace musel {

/// A large random chain for solver benchmarks: n unnamed states, each with
/// min(successors, n) distinct successors drawn uniformly (a state may be its own
/// successor), on events "e0", "e1", ... (transition k of every state uses event ek).
/// Each state's total cost T(q) is uniform in [total_cost_lo, total_cost_hi] and is split
/// among its transitions in random proportions; χ is uniform in [0, 1]. The first
/// round(controllable_fraction · successors) events are controllable. State 0 is initial.
/// Throws model_error unless 0 ≤ total_cost_lo ≤ total_cost_hi < 1 and
/// 0 ≤ controllable_fraction ≤ 1.
///
///     automaton g = random_chain(1'000'000);  // 10^7 transitions, τ ≤ 0.99
automaton random_chain(std::size_t n, std::size_t successors = 10, double total_cost_lo = 0.90,
                       double total_cost_hi = 0.99, double controllable_fraction = 0.0,
                       std::uint64_t seed = 1);

/// The plant of the synthesis benchmark (bench/bench_synth.cpp, bench/README.md): random_chain
/// with the first round(controllable_fraction · successors) events controllable and χ mapped
/// from [0, 1] to [−1, 1] (χ' = 2χ − 1), so that disabling a transition can pay. Throws as
/// random_chain.
///
///     automaton g = random_synthesis_plant(1'000'000);  // bench_synth's 10^6-state plant
automaton random_synthesis_plant(std::size_t n, std::size_t successors = 10,
                                 double total_cost_lo = 0.90, double total_cost_hi = 0.99,
                                 double controllable_fraction = 0.5, std::uint64_t seed = 2024);

/// A small random plant for cross-checks: states "q0", "q1", ... (q0 initial), events
/// "c0".."c{controllable-1}" (controllable) then "u0", "u1", ... (uncontrollable), `events`
/// in all. Each δ(q, σ) is defined with probability `density`, to a uniformly drawn target
/// (self-loops included). A state with transitions gets a total cost T(q) uniform in
/// [0.5, 0.95], split among them in random proportions. χ is 0 (unmarked) with probability
/// 1/4, otherwise uniform in [−1, 1]. Throws model_error when controllable > events or
/// density is outside [0, 1].
///
///     automaton g = random_plant(6, 3, 2, 0.5, 42);  // q0..q5, events c0 c1 u0
automaton random_plant(std::size_t states, std::size_t events, std::size_t controllable,
                       double density, std::uint64_t seed);

}  // namespace musel
