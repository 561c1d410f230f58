// musel measure: the language measure μ = (I − Π)⁻¹ χ of a plant.
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/io/results_json.hpp"
#include "musel/measure/measure.hpp"

namespace musel::cli {

namespace {
struct measure_args {
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  std::string solver = "auto";
  double tolerance = 1e-12;
  std::size_t max_iterations = 100000;
  std::vector<std::string> only_states;
  common_options common;
};

void run_measure(const measure_args& a) {
  measure_options options;
  options.method = parse_solver_method(a.solver);
  options.tolerance = a.tolerance;
  options.max_iterations = a.max_iterations;
  automaton plant = load_plant(a.model, a.costs, &a.common);
  if (plant.initial() == no_state)
    throw model_error(a.model.string() + ": the plant has no initial state");
  measure_result r = measure(plant, options);
  const solve_report& rep = r.report;

  std::vector<state_id> shown;
  for (const auto& name : a.only_states) {
    auto s = plant.find_state(name);
    if (!s) throw usage_error(fmt::format("--state: no state '{}' in {}", name, a.model.string()));
    shown.push_back(*s);
  }
  if (rep.ill_conditioned)
    warn(a.common, fmt::format("largest row sum of Pi is {} (within 1e-6 of 1): the system is "
                               "ill-conditioned and mu may be inaccurate",
                               rep.max_row_sum));
  if (rep.status != solve_status::converged)
    warn(a.common,
         fmt::format("solver {} {} after {} iterations (error bound {:.3g})", to_string(rep.method),
                     to_string(rep.status), rep.iterations, rep.error_bound));

  const state_id q0 = plant.initial();
  if (a.common.json) {
    nlohmann::json j = measure_to_json(plant, r);
    j["model"] = a.model.string();
    print_json(j);
    if (rep.status != solve_status::converged) throw model_error("the solve did not converge");
    return;
  }

  std::cout << fmt::format("{}: {} states, {} transitions, initial state '{}'\n",
                           plant.name().empty() ? a.model.string() : plant.name(),
                           plant.num_states(), plant.num_transitions(), plant.state_name(q0));
  std::cout << fmt::format(
      "solver: {} ({}), {} iterations, residual {:.3g}, certified error <= {:.3g}, max row sum "
      "{:.6g}\n\n",
      to_string(rep.method), to_string(rep.status), rep.iterations, rep.residual, rep.error_bound,
      rep.max_row_sum);
  if (shown.empty()) {
    const std::size_t limit = 60;
    for (state_id s = 0; s < plant.num_states() && s < limit; ++s) shown.push_back(s);
    if (plant.num_states() > limit)
      std::cerr << fmt::format("musel: showing the first {} of {} states (--json gives all)\n",
                               limit, plant.num_states());
  }
  std::size_t width = 5;
  for (state_id s : shown) width = std::max(width, plant.state_name(s).size());
  std::cout << fmt::format("{:<{}}  {:>8}  {:>16}\n", "state", width, "chi", "mu");
  for (state_id s : shown)
    std::cout << fmt::format("{:<{}}  {:>8}  {:>16.12g}\n", plant.state_name(s), width,
                             number(plant.chi(s)), r.mu[s]);
  std::cout << fmt::format("\nmu({}) = {:.12g}\n", plant.state_name(q0), r.mu[q0]);
  if (rep.status != solve_status::converged) throw model_error("the solve did not converge");
}
}  // namespace

void register_measure(CLI::App& app) {
  auto a = std::make_shared<measure_args>();
  CLI::App* cmd = app.add_subcommand("measure", "Compute the language measure mu of a plant");
  cmd->add_option("model", a->model, "Model file (.yaml, .json, .gen)")->required();
  cmd->add_option("--costs", a->costs,
                  "CSV of event costs state,event,cost (overrides the model's)");
  cmd->add_option("--solver", a->solver, "auto, direct, gauss-seidel or bicgstab")
      ->check(CLI::IsMember({"auto", "direct", "gauss-seidel", "bicgstab"}))
      ->capture_default_str();
  cmd->add_option("--tolerance", a->tolerance, "Certified error target of iterative solvers")
      ->capture_default_str();
  cmd->add_option("--max-iterations", a->max_iterations, "Iteration cap of iterative solvers")
      ->capture_default_str();
  cmd->add_option("--state", a->only_states, "Only show these states (repeatable)");
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_measure(*a); });
}

}  // namespace musel::cli
