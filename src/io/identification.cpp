// The identification's encoders: one JSON object and the history CSV for every front-end.
#include "musel/io/identification.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "util/text.hpp"

namespace musel {

nlohmann::json identification_to_json(const identification& id, bool per_state) {
  const automaton& g = id.plant;
  nlohmann::json j;
  j["missions"] = id.missions;
  j["events"] = id.events;
  j["resyncs"] = id.resyncs;
  j["theta"] = id.theta;
  j["alpha"] = id.alpha;
  j["states"] = g.num_states();
  j["visited"] = g.num_states() - id.unvisited.size();
  j["min_visits"] = id.min_visits();
  j["worst_epsilon"] = id.min_visits() ? nlohmann::json(id.worst_epsilon()) : nlohmann::json();
  j["unobserved_transitions"] = id.unobserved;
  j["unmodelled_events"] = id.unmodelled.size();
  if (per_state) {
    nlohmann::json states = nlohmann::json::array();
    for (state_id q = 0; q < g.num_states(); ++q)
      states.push_back(
          {{"state", g.state_name(q)},
           {"visits", id.visits[q]},
           {"unmodelled", id.others[q]},
           {"epsilon", id.visits[q] ? nlohmann::json(id.epsilon[q]) : nlohmann::json(nullptr)}});
    j["per_state"] = std::move(states);
  }
  nlohmann::json unmodelled = nlohmann::json::array();
  for (const auto& u : id.unmodelled)
    unmodelled.push_back({{"state", g.state_name(u.state)},
                          {"event", u.event},
                          {"count", u.count},
                          {"in_alphabet", u.in_alphabet},
                          {"first_line", u.first_line}});
  j["unmodelled"] = std::move(unmodelled);
  nlohmann::json unvisited = nlohmann::json::array();
  for (state_id q : id.unvisited) unvisited.push_back(g.state_name(q));
  j["unvisited"] = std::move(unvisited);
  return j;
}

std::string history_csv(const identification& id) {
  std::string out = "state,event,visits,step,estimate\n";
  for (const entry_history& h : id.history) {
    const std::string s = detail::csv_field(id.plant.state_name(h.state));
    const std::string e = detail::csv_field(id.plant.events().name(h.event));
    for (std::size_t i = 0; i < h.visits.size(); ++i)
      out += fmt::format("{},{},{},{},{}\n", s, e, h.visits[i], h.step[i], h.estimate[i]);
  }
  return out;
}

std::string accuracy_phrase(const identification& id) {
  if (id.min_visits() == 0) return "";
  const double eps = id.worst_epsilon();
  if (eps >= 1.0)
    return fmt::format(
        "no Hoeffding accuracy at confidence {}: too few visits, the bound at {} is {:.4f}",
        1.0 - id.alpha, id.min_visits(), eps);
  return fmt::format("Hoeffding accuracy {:.4f} at confidence {}", eps, 1.0 - id.alpha);
}

}  // namespace musel
