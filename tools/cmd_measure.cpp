// musel measure: the language measure μ = (I − Π)⁻¹ χ of a plant.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "engine_petsc.hpp"
#include "musel/error.hpp"
#include "musel/io/results_json.hpp"
#include "musel/measure/measure.hpp"
#include "progress.hpp"

namespace musel::cli {

namespace {
struct measure_args {
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  std::string solver = "auto";
  double tolerance = 1e-12;
  std::size_t max_iterations = 100000;
  std::vector<std::string> only_states;
  bool all = false;
  std::optional<std::filesystem::path> csv;
  engine_options engine;
  common_options common;
};

void run_measure(const measure_args& a) {
  measure_options options;
  options.method = parse_solver_method(a.solver);
  options.tolerance = a.tolerance;
  options.max_iterations = a.max_iterations;
  check_engine(a.engine);
  if (a.engine.per_rank && !a.csv) throw usage_error("--per-rank needs --csv FILE");
  check_output(a.csv, inputs_of(a.model, a.costs), a.common);
  terminal_progress progress("measure", !a.common.quiet);
  options.on_iteration = [&](std::size_t it, double estimate) {
    progress.count(it, options.max_iterations, "iterations",
                   fmt::format("error about {:.2g}, target {:.2g}", estimate, options.tolerance));
  };
  automaton plant;
  measure_result r;
  if (a.engine.engine == "petsc") {
    // Every rank reads its rows; only rank 0 goes on, to print.
    auto run = measure_on_petsc(
        {a.model, a.costs.has_value(), [&] { return load_plant(a.model, a.costs, a.common); }},
        options, a.engine, a.csv);
    if (!run) return;
    r = std::move(run->result);
    if (a.engine.per_rank) {
      std::cout << fmt::format(
          "{}: {} states; solver bicgstab (PETSc), {} iterations, certified error <= {:.3g}; mu "
          "written per rank to {}.<rank>\n",
          a.model.string(), run->states, r.report.iterations, r.report.error_bound,
          a.csv->string());
      if (r.report.status != solve_status::converged)
        throw model_error("the solve did not converge");
      return;
    }
    plant = std::move(run->plant);
  } else {
    plant = load_plant(a.model, a.costs, a.common);
    if (plant.initial() == no_state)
      throw model_error(a.model.string() + ": the plant has no initial state");
    r = measure(plant, options);
  }
  progress.clear();
  const solve_report& rep = r.report;

  std::vector<state_id> shown;
  for (const auto& name : a.only_states) {
    auto s = plant.find_state(name);
    if (!s) throw usage_error(fmt::format("--state: no state '{}' in {}", name, a.model.string()));
    shown.push_back(*s);
  }
  // A bound that cannot be certified (a row sum that rounds up to 1) is a failure that says
  // where, not "certified error <= inf" and exit 0.
  std::string uncertified;
  if (!std::isfinite(rep.error_bound) && rep.status != solve_status::failed) {
    const std::vector<double> totals = total_costs(plant);
    const auto worst =
        static_cast<state_id>(std::max_element(totals.begin(), totals.end()) - totals.begin());
    uncertified = fmt::format(
        "{}: the error of mu cannot be certified: the costs of state {} sum to {} (1 - {:.3g}), "
        "too close to 1 for a finite bound 1/(1 - tau) in double precision; lower them",
        a.model.string(), quote_for_message(plant.state_name(worst)), number(totals[worst]),
        1.0 - totals[worst]);
  }
  if (rep.ill_conditioned)
    warn(a.common, fmt::format("largest row sum of Pi is {} (within 1e-6 of 1): the system is "
                               "ill-conditioned and mu may be inaccurate",
                               rep.max_row_sum));
  if (rep.status != solve_status::converged && uncertified.empty())
    warn(a.common,
         fmt::format("solver {} {} after {} iterations (error bound {:.3g})", to_string(rep.method),
                     to_string(rep.status), rep.iterations, rep.error_bound));

  const state_id q0 = plant.initial();
  if (a.csv && uncertified.empty()) write_file_atomically(*a.csv, measure_csv(plant, r));
  if (a.common.json) {
    nlohmann::json j = measure_to_json(plant, r);
    j["model"] = a.model.string();
    if (a.csv) j["csv"] = a.csv->string();
    print_json(j);
    if (!uncertified.empty()) throw model_error(uncertified);
    if (rep.status != solve_status::converged) throw model_error("the solve did not converge");
    return;
  }
  if (!uncertified.empty()) throw model_error(uncertified);

  std::cout << fmt::format("{}: {} states, {} transitions, initial state '{}'\n",
                           printable(plant.name().empty() ? a.model.string() : plant.name()),
                           plant.num_states(), plant.num_transitions(),
                           printable(plant.state_name(q0)));
  std::cout << fmt::format(
      "solver: {} ({}), {} iterations, residual {:.3g}, certified error <= {:.3g}, max row sum "
      "{:.6g}\n\n",
      to_string(rep.method), to_string(rep.status), rep.iterations, rep.residual, rep.error_bound,
      rep.max_row_sum);
  std::size_t left_out = 0;
  if (shown.empty()) {
    const std::size_t limit = a.all ? plant.num_states() : 60;
    for (state_id s = 0; s < plant.num_states() && s < limit; ++s) shown.push_back(s);
    left_out = plant.num_states() - shown.size();
  }
  std::size_t width = 5;
  for (state_id s : shown) width = std::max(width, printable(plant.state_name(s)).size());
  std::cout << fmt::format("{:<{}}  {:>8}  {:>16}\n", "state", width, "chi", "mu");
  for (state_id s : shown)
    std::cout << fmt::format("{:<{}}  {:>8}  {:>16.12g}\n", printable(plant.state_name(s)), width,
                             number(plant.chi(s)), r.mu[s]);
  if (left_out > 0)
    std::cout << fmt::format(
        "... {} more states left out (--all shows them, --csv FILE writes "
        "every state)\n",
        left_out);
  std::cout << fmt::format("\nmu({}) = {:.12g}\n", printable(plant.state_name(q0)), r.mu[q0]);
  if (a.csv)
    std::cout << fmt::format("mu of {} states written to {}\n", plant.num_states(),
                             a.csv->string());
  if (rep.status != solve_status::converged) throw model_error("the solve did not converge");
}
}  // namespace

void register_measure(CLI::App& app) {
  auto a = std::make_shared<measure_args>();
  CLI::App* cmd = app.add_subcommand("measure", "Compute the language measure mu of a plant");
  cmd->add_option("model", a->model, "Model file (.yaml, .json, .gen)")->required();
  add_costs_options(*cmd, a->costs, a->common,
                    "CSV of event costs state,event,cost (overrides the model's)");
  cmd->add_option("--solver", a->solver, "auto, direct, gauss-seidel or bicgstab")
      ->check(CLI::IsMember({"auto", "direct", "gauss-seidel", "bicgstab"}))
      ->capture_default_str();
  add_real_option(*cmd, "--tolerance", a->tolerance, "Certified error target of iterative solvers",
                  {0.0, 1.0, true, false})
      ->capture_default_str();
  add_whole_option(*cmd, "--max-iterations", a->max_iterations,
                   "Iteration cap of iterative solvers", 1, 1000000000)
      ->capture_default_str();
  cmd->add_option("--state", a->only_states, "Only show these states (repeatable)");
  cmd->add_flag("--all", a->all, "Show every state (default: the first 60)");
  cmd->add_option("--csv", a->csv, "Write state,mu,chi,error_bound of every state as CSV");
  add_engine_options(*cmd, a->engine, true);
  add_output_options(*cmd, a->common, false);
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_measure(*a); });
}

}  // namespace musel::cli
