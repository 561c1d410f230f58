// The JSON encoders of the toolkit's results.
#include "musel/io/results_json.hpp"

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "musel/error.hpp"
#include "musel/io/supervisor_file.hpp"
#include "util/text.hpp"

namespace musel {

nlohmann::json automaton_summary_json(const automaton& g) {
  std::size_t controllable = 0;
  for (event_id e : g.alphabet())
    if (g.events().controllable(e)) ++controllable;
  nlohmann::json j;
  j["name"] = g.name();
  j["states"] = g.num_states();
  j["transitions"] = g.num_transitions();
  j["events"] = g.alphabet().size();
  j["controllable_events"] = controllable;
  j["marked"] = g.num_marked();
  j["initial"] =
      g.initial() == no_state ? nlohmann::json(nullptr) : nlohmann::json(g.state_name(g.initial()));
  j["has_costs"] = g.has_costs();
  return j;
}

nlohmann::json solve_report_json(const solve_report& r) {
  return {{"method", to_string(r.method)},        {"status", to_string(r.status)},
          {"iterations", r.iterations},           {"residual", r.residual},
          {"error_bound", r.error_bound},         {"max_row_sum", r.max_row_sum},
          {"ill_conditioned", r.ill_conditioned}, {"seconds", r.seconds}};
}

std::string measure_csv(const automaton& plant, const measure_result& r) {
  std::string out = "state,mu,chi,error_bound\n";
  for (state_id q = 0; q < plant.num_states() && q < r.mu.size(); ++q)
    out += fmt::format("{},{},{},{}\n", detail::csv_field(plant.state_name(q)), r.mu[q],
                       plant.chi(q), r.report.error_bound);
  return out;
}

nlohmann::json measure_to_json(const automaton& plant, const measure_result& r) {
  const state_id q0 = plant.initial();
  if (q0 == no_state) throw model_error("measure_to_json: the plant has no initial state");
  nlohmann::json j;
  j["states"] = plant.state_names();
  j["mu"] = r.mu;
  j["chi"] = std::vector<double>(plant.chi().begin(), plant.chi().end());
  j["initial"] = plant.state_name(q0);
  j["mu_initial"] = r.mu[q0];
  j["solver"] = solve_report_json(r.report);
  return j;
}

nlohmann::json synthesis_iteration_json(const synthesis_iteration& it) {
  return {{"k", it.k},
          {"mu_initial", it.mu_initial},
          {"changed", it.changed},
          {"largest_change", it.largest_change},
          {"largest_decrease", it.largest_decrease},
          {"solve", {{"iterations", it.solver_iterations}, {"seconds", it.solve_seconds}}},
          {"improve", {{"seconds", it.improve_seconds}}}};
}

nlohmann::json synthesis_to_json(const automaton& plant, const synthesis_result& r) {
  const state_id q0 = plant.initial();
  if (q0 == no_state) throw model_error("synthesis_to_json: the plant has no initial state");
  nlohmann::json j;
  j["rule"] = to_string(r.rule);
  j["convention"] = to_string(r.conv);
  j["single"] = r.single;
  j["allow_deadlock"] = r.allow_deadlock;
  j["iterations"] = nlohmann::json::array();
  for (const auto& it : r.iterations) j["iterations"].push_back(synthesis_iteration_json(it));
  j["states"] = plant.state_names();
  j["mu"] = r.mu;
  j["initial"] = plant.state_name(q0);
  j["mu_initial"] = r.mu[q0];
  j["enabled"] = state_feedback_to_json(plant, r.policy)["enabled"];
  j["converged"] = r.converged;
  j["certificate"] = r.certificate;
  j["certificate_state"] = r.certificate_state == no_state
                               ? nlohmann::json(nullptr)
                               : nlohmann::json(plant.state_name(r.certificate_state));
  j["warnings"] = r.warnings;
  return j;
}

nlohmann::json comparison_to_json(const loop_comparison& c) {
  nlohmann::json j;
  j["supervisors"] = nlohmann::json::array();
  for (const auto& e : c.loops)
    j["supervisors"].push_back(
        {{"name", e.name},
         {"kind", e.kind},
         {"file", e.file.empty() ? nlohmann::json(nullptr) : nlohmann::json(e.file)},
         {"states", e.cl.loop.num_states()},
         {"transitions", e.cl.loop.num_transitions()},
         {"disabled", e.cl.disabled.size()},
         {"mu_initial", e.mu[e.cl.loop.initial()]}});
  j["dominance"] = nlohmann::json::array();
  for (std::size_t x = 0; x < c.loops.size(); ++x)
    for (std::size_t y = x + 1; y < c.loops.size(); ++y) {
      const dominance& d = c.pairs[x][y];
      j["dominance"].push_back({{"first", c.loops[x].name},
                                {"second", c.loops[y].name},
                                {"first_dominates", d.first_dominates},
                                {"second_dominates", d.second_dominates},
                                {"pairs", d.pairs},
                                {"largest_gain", d.largest_gain},
                                {"largest_loss", d.largest_loss}});
    }
  return j;
}

}  // namespace musel
