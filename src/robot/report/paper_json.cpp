// `musel paper --json`: the experiment's results as one JSON object (docs/paper.md, "JSON").
#include <nlohmann/json.hpp>

#include "musel/io/identification.hpp"
#include "musel/robot/report/paper.hpp"
#include "musel/robot/stats/stats.hpp"

namespace musel {

namespace {

// A contender: every statistic (statistics_to_json), its size, and "cumulative", the name
// docs/paper.md gives cumulative_performance.
nlohmann::json supervisor_json(const paper_supervisor& s) {
  nlohmann::json j = statistics_to_json(s.stats);
  j["states"] = s.states;
  j["transitions"] = s.transitions;
  j["mu_initial"] = s.mu_initial;
  j["cumulative"] = s.stats.cumulative_performance();
  return j;
}

nlohmann::json optional_json(const std::optional<std::size_t>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

// The adaptation experiment: the keys of docs/paper.md, "JSON", without wall times.
nlohmann::json adaptation_json(const adaptation_experiment_result& a) {
  nlohmann::json change = nlohmann::json::object();
  for (const auto& [field, factor] : a.change) change[field] = factor;
  std::vector<std::size_t> redesigns, failed;
  for (const auto& s : a.swaps) redesigns.push_back(s.mission);
  for (const auto& s : a.failed_swaps) failed.push_back(s.mission);
  nlohmann::json contenders = nlohmann::json::object();
  for (const auto& c : a.contenders)
    contenders[c.key] = {{"name", c.name},
                         {"cumulative_after_change", c.cumulative_after_change},
                         {"cumulative", c.cumulative.empty() ? 0.0 : c.cumulative.back()},
                         {"robots_lost_after_change", c.robots_lost_after_change},
                         {"robots_lost", c.robots_lost}};
  const adaptation_options& o = a.adapt;
  return {{"change_at", a.change_at},
          {"change", change},
          {"missions", a.missions},
          {"seed", a.seed},
          {"detection_delay",
           a.detection_delay ? nlohmann::json(*a.detection_delay) : nlohmann::json(nullptr)},
          {"redesigns", redesigns},
          {"failed_redesigns", failed},
          {"redesigns_before_change", a.redesigns_before_change},
          {"alpha_spent", a.alpha_spent},
          {"tests", a.tests},
          {"false_redesigns", a.false_redesigns.size()},
          {"false_redesign_missions", a.false_redesigns},
          {"design_corrections", a.design_corrections},
          {"stationary_missions", a.stationary_missions},
          {"stationary_seed", a.stationary_seed},
          {"stationary_alpha_spent", a.stationary_alpha_spent},
          {"stationary_tests", a.stationary_tests},
          {"identify_missions", a.before.missions},
          {"mu_after_change", {{"fixed", a.fixed_mu_after}, {"oracle", a.oracle_mu_after}}},
          {"differing_states", a.differing_states},
          {"options",
           {{"window", o.window},
            {"epsilon", o.drift.epsilon},
            {"delta", o.drift.delta},
            {"min_visits", o.drift.min_visits},
            {"tests_per_window", o.drift.tests_per_window},
            {"theta", o.theta}}},
          {"contenders", contenders}};
}

}  // namespace

nlohmann::json paper_to_json(const paper_result& r, const std::filesystem::path& out) {
  nlohmann::json j;
  j["seed"] = r.seed;
  j["identify_seed"] = r.identify_seed;
  j["learning_seed"] = r.learning_seed;
  j["robot_dir"] = r.robot_dir.generic_string();
  j["out"] = out.generic_string();
  j["files"] = r.files;
  j["convention"] = "redistribute";
  j["plant"] = {{"states", r.plant_states},
                {"transitions", r.plant_transitions},
                {"events", r.plant_events},
                {"controllable_events", r.controllable_events}};
  j["identification"] = identification_to_json(r.id, false);
  auto iterations = [](const synthesis_result& s) {
    nlohmann::json v = nlohmann::json::array();
    for (const auto& it : s.iterations) v.push_back(it.mu_initial);
    return v;
  };
  j["table2"] = {{"paper", iterations(r.paper_rule)}, {"optimal", iterations(r.optimal_rule)}};
  nlohmann::json sups = nlohmann::json::object();
  for (const auto& s : r.supervisors) sups[s.key] = supervisor_json(s);
  j["supervisors"] = sups;
  const qlearning_result& q = r.learning;
  nlohmann::json curve = nlohmann::json::array();
  for (const auto& c : q.curve)
    curve.push_back({{"missions", c.missions},
                     {"events", c.events},
                     {"exploration", c.exploration},
                     {"mu_greedy", c.mu_greedy},
                     {"mean_performance", c.mean_performance},
                     {"gap", c.gap}});
  j["q_learning"] = {{"missions", q.missions},
                     {"events", q.events},
                     {"table_size", q.table_size},
                     {"visited_entries", q.visited_entries},
                     {"updates", q.updates},
                     {"target", r.learning_options.target},
                     {"missions_to_target", optional_json(q.missions_to_target)},
                     {"missions_to_stay", optional_json(q.missions_to_stay)},
                     {"mu_initial", q.mu_initial},
                     {"mu_star", r.mu_star},
                     {"mu_star_single", r.mu_star_single},
                     {"gap", q.curve.back().gap},
                     {"seconds", q.seconds},
                     {"curve", curve}};
  nlohmann::json t4 = nlohmann::json::array();
  for (const auto& t : r.table4)
    t4.push_back(
        {{"item", t.item}, {"q_learning", t.q_learning}, {"mu_selection", t.mu_selection}});
  j["table4"] = t4;
  if (r.enki) {
    const paper_enki_result& e = *r.enki;
    nlohmann::json esups = nlohmann::json::object();
    for (const auto& s : e.supervisors) esups[s.key] = supervisor_json(s);
    nlohmann::json stages = nlohmann::json::array();
    for (const auto& st : e.bed.stages)
      stages.push_back({{"stage", st.stage},
                        {"seconds", st.run.seconds},
                        {"simulated_seconds", st.run.simulated_seconds},
                        {"control_steps", st.run.control_steps},
                        {"round_trips", st.run.requests},
                        {"dcm_errors", st.run.dcm_errors}});
    j["enki"] = {{"arena", e.arena.generic_string()},
                 {"robots", e.robots},
                 {"identify_seed", e.bed.identify_seed},
                 {"identification", identification_to_json(e.bed.id, false)},
                 {"mu_star", e.mu_star},
                 {"optimum_is_best", e.optimum_is_best},
                 {"supervisors", esups},
                 {"conclusions", e.conclusions},
                 {"stages", stages},
                 {"seconds", e.bed.seconds}};
    if (e.adaptation) j["enki"]["adaptation"] = adaptation_json(*e.adaptation);
  }
  if (r.adaptation) j["adaptation"] = adaptation_json(*r.adaptation);
  j["optimum_is_best"] = r.optimum_is_best;
  j["conclusions"] = r.conclusions;
  j["warnings"] = r.warnings;
  nlohmann::json times = nlohmann::json::object();
  for (const auto& t : r.times) times[t.stage] = t.seconds;
  j["times"] = times;
  j["seconds"] = r.seconds;
  return j;
}

}  // namespace musel
