#pragma once
/// The JSON of the toolkit's results, one encoder each, for every front-end (`musel ... --json`,
/// the server, bindings): an automaton's figures, a measure, a synthesis (docs/cli.md lists
/// the keys).
#include <nlohmann/json_fwd.hpp>

#include "musel/automaton/automaton.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/supervisor.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel {

/// {"name", "states", "transitions", "events", "controllable_events", "marked", "initial"
/// (null without one), "has_costs"}.
nlohmann::json automaton_summary_json(const automaton& g);

/// {"method", "status", "iterations", "residual", "error_bound", "max_row_sum",
/// "ill_conditioned", "seconds"}.
nlohmann::json solve_report_json(const solve_report& r);

/// {"states": [names], "mu", "chi", "initial", "mu_initial", "solver": solve_report_json}.
/// Throws model_error for a plant without initial state.
nlohmann::json measure_to_json(const automaton& plant, const measure_result& r);

/// The measure as CSV for spreadsheets and scripts: a header `state,mu,chi,error_bound`, then
/// one row per state (the bound is the solve's certified ‖μ − μ̂‖∞, the same on every row).
std::string measure_csv(const automaton& plant, const measure_result& r);

/// {"k", "mu_initial", "changed", "largest_change", "largest_decrease", "solve":
/// {"iterations", "seconds"}, "improve": {"seconds"}}.
nlohmann::json synthesis_iteration_json(const synthesis_iteration& it);

/// {"rule", "convention", "single", "allow_deadlock", "iterations": [...], "states", "mu",
/// "initial", "mu_initial", "enabled" (the policy JSON's map), "converged", "certificate",
/// "certificate_state" (null when none), "warnings"}.
nlohmann::json synthesis_to_json(const automaton& plant, const synthesis_result& r);

/// {"supervisors": [{"name", "kind", "file" (null when none), "states", "transitions",
/// "disabled", "mu_initial"}], "dominance": [{"first", "second", "first_dominates",
/// "second_dominates", "pairs", "largest_gain", "largest_loss"}]} (each unordered pair once).
nlohmann::json comparison_to_json(const loop_comparison& c);

}  // namespace musel
