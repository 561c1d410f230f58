#pragma once
/// What an identification found, as JSON (`musel identify --json`, the "identification" of
/// `musel evaluate --json` and `musel paper --json`) and its convergence as CSV (Figure 4).
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "musel/identify/identify.hpp"

namespace musel {

/// {"missions", "events", "resyncs", "theta", "alpha", "states", "visited", "min_visits",
/// "worst_epsilon" (null when a state was never visited), "unobserved_transitions",
/// "unmodelled_events" (how many distinct), "unmodelled": [{"state", "event", "count",
/// "in_alphabet", "first_line"}], "unvisited": [state names]}, and with per_state
/// "per_state": [{"state", "visits", "unmodelled", "epsilon"}] (docs/cli.md).
nlohmann::json identification_to_json(const identification& id, bool per_state = true);

/// The accuracy at the fewest visits for a person: "Hoeffding accuracy 0.0412 at confidence
/// 0.95", or, where the bound says nothing (above 1), "no Hoeffding accuracy at confidence
/// 0.95: too few visits, the bound at 1 is 1.3581". Empty when a state was never visited.
std::string accuracy_phrase(const identification& id);

/// The histories as CSV: `state,event,visits,step,estimate` (Figure 4 of the paper).
std::string history_csv(const identification& id);

}  // namespace musel
