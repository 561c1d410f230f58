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

/// The histories as CSV: `state,event,visits,step,estimate` (Figure 4 of the paper).
std::string history_csv(const identification& id);

}  // namespace musel
