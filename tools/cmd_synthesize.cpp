// musel synthesize: a μ-optimal (or the paper's) supervisor and its closed loop.
#include <fmt/format.h>
#include <unistd.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "engine_petsc.hpp"
#include "musel/io/dot.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/results_json.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/synth/supervisor.hpp"
#include "musel/synth/synthesize.hpp"
#include "progress.hpp"

namespace musel::cli {

namespace {
struct synthesize_args {
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  std::string rule = "optimal";
  std::string convention = "redistribute";
  bool single = false;
  bool allow_deadlock = false;
  double tolerance = 1e-9;
  std::size_t max_iterations = 1000;
  std::string solver = "auto";
  std::optional<std::filesystem::path> output;
  std::optional<std::filesystem::path> dot;
  engine_options engine;
  common_options common;
};

void run_synthesize(const synthesize_args& a) {
  synthesis_options o;
  o.rule = parse_synthesis_rule(a.rule);
  o.conv = parse_convention(a.convention);
  o.single = a.single;
  o.allow_deadlock = a.allow_deadlock;
  o.tolerance = a.tolerance;
  o.max_iterations = a.max_iterations;
  o.measure.method = a.solver == "auto" ? solver_method::automatic : parse_solver_method(a.solver);
  if (o.rule == synthesis_rule::paper && (a.single || a.allow_deadlock))
    throw usage_error("--single and --allow-deadlock apply to --rule optimal only");
  check_engine(a.engine);
  check_output(a.output, inputs_of(a.model, a.costs), a.common);
  check_output(a.dot, inputs_of(a.model, a.costs), a.common);
  // A line per policy evaluation on a terminal (they are few and each says what changed),
  // and the solver's progress within one while it runs.
  terminal_progress progress("synthesize", !a.common.quiet);
  if (progress.shown()) {
    o.on_iteration = [&](const synthesis_iteration& it, std::span<const double>) {
      progress.clear();
      std::cerr << fmt::format("musel: iteration {}: mu(initial) {:.12g}, {} states changed\n",
                               it.k, it.mu_initial, it.changed);
    };
    o.measure.on_iteration = [&](std::size_t it, double estimate) {
      progress.count(it, 0, "solver iterations", fmt::format("error about {:.2g}", estimate));
    };
  }

  automaton plant;
  synthesis_result r;
  if (a.engine.engine == "petsc") {
    // Every rank reads its rows; only rank 0 goes on, to print.
    auto run = synthesize_on_petsc(
        {a.model, a.costs.has_value(), [&] { return load_plant(a.model, a.costs, a.common); }}, o,
        a.engine);
    if (!run) return;
    plant = std::move(run->plant);
    r = std::move(run->result);
  } else {
    plant = load_plant(a.model, a.costs, a.common);
    if (plant.initial() == no_state)
      throw model_error(a.model.string() + ": the plant has no initial state");
    r = synthesize(plant, o);
  }
  progress.clear();
  for (const auto& w : r.warnings) warn(a.common, w);

  if (a.output || a.dot) {
    closed_loop cl = apply(plant, r.policy, r.conv);
    if (a.output) {
      if (a.output->extension() == ".dot")
        write_file_atomically(*a.output, closed_loop_dot(plant, cl));
      else
        write_output(cl.loop, *a.output, a.common);
    }
    if (a.dot) write_file_atomically(*a.dot, closed_loop_dot(plant, cl));
  }

  const state_id q0 = plant.initial();
  // States with controllable events, and the ones they leave enabled.

  if (a.common.json) {
    nlohmann::json j = synthesis_to_json(plant, r);
    j["model"] = a.model.string();
    j["tolerance"] = o.tolerance;
    j["output"] = a.output ? nlohmann::json(a.output->string()) : nlohmann::json(nullptr);
    j["dot"] = a.dot ? nlohmann::json(a.dot->string()) : nlohmann::json(nullptr);
    print_json(j);
  } else {
    std::cout << fmt::format(
        "{}: {} states, {} transitions; rule {}{}, convention {}\n\n",
        plant.name().empty() ? a.model.string() : plant.name(), plant.num_states(),
        plant.num_transitions(), to_string(r.rule),
        r.single ? " (single)" : (r.allow_deadlock ? " (deadlocks allowed)" : ""),
        to_string(r.conv));
    const std::string mu_head = fmt::format("mu({})", plant.state_name(q0));
    std::cout << fmt::format("{:>4}  {:>18}  {:>8}  {:>14}\n", "k", mu_head, "changed",
                             "largest change");
    for (const auto& it : r.iterations)
      std::cout << fmt::format("{:>4}  {:>18.12g}  {:>8}  {:>14.6g}\n", it.k, it.mu_initial,
                               it.changed, it.largest_change);
    std::cout << fmt::format(
        "\n{} after {} policy evaluation{}; certificate: the largest one-step improvement left "
        "is {:.3g} ({} the tolerance {:.3g})\n",
        r.converged ? "converged" : "NOT converged", r.iterations.size(),
        r.iterations.size() == 1 ? "" : "s", r.certificate,
        r.certificate <= o.tolerance ? "within" : "ABOVE", o.tolerance);
    std::cout << "\npolicy (state: enabled controllable events)\n";
    const std::vector<controlled_state> enabled = controlled_states(plant, r.policy);
    const std::size_t limit = 60;
    std::size_t width = 5;
    for (std::size_t i = 0; i < enabled.size() && i < limit; ++i)
      width = std::max(width, plant.state_name(enabled[i].state).size());
    for (std::size_t i = 0; i < enabled.size() && i < limit; ++i) {
      std::string list;
      for (event_id e : enabled[i].enabled)
        list += (list.empty() ? "" : " ") + plant.events().name(e);
      std::cout << fmt::format("  {:<{}}  {}\n", plant.state_name(enabled[i].state), width,
                               list.empty() ? "(none)" : list);
    }
    if (enabled.empty()) std::cout << "  (no state has controllable events)\n";
    if (enabled.size() > limit)
      std::cerr << fmt::format(
          "musel: showing the first {} of {} controlled states (--json gives all)\n", limit,
          enabled.size());
    std::cout << fmt::format("\nmu({}) = {:.12g}\n", plant.state_name(q0), r.mu[q0]);
  }
  if (!r.converged) throw model_error("synthesis did not converge");
}
}  // namespace

void register_synthesize(CLI::App& app) {
  auto a = std::make_shared<synthesize_args>();
  CLI::App* cmd = app.add_subcommand("synthesize",
                                     "Synthesise a supervisor maximising the language measure mu");
  cmd->add_option("model", a->model, "Model file (.yaml, .json, .gen)")->required();
  add_costs_options(*cmd, a->costs, a->common,
                    "CSV of event costs state,event,cost (overrides the model's)");
  cmd->add_option("--rule", a->rule,
                  "optimal (policy iteration) or paper (Section IV as published)")
      ->check(CLI::IsMember({"optimal", "paper"}))
      ->capture_default_str();
  add_convention_option(*cmd, a->convention,
                        "Cost of disabled events: redistribute (the paper's) or selfloop");
  cmd->add_flag("--single", a->single,
                "Exactly one controllable event enabled per state (Theorem 4.2's action space)");
  cmd->add_flag("--allow-deadlock", a->allow_deadlock,
                "Allow disabling every event of a state without uncontrollable events");
  add_real_option(*cmd, "--tolerance", a->tolerance, "Switch a choice only on a larger improvement",
                  {0.0, 1.0})
      ->capture_default_str();
  add_whole_option(*cmd, "--max-iterations", a->max_iterations, "Cap on policy evaluations", 1,
                   1000000)
      ->capture_default_str();
  cmd->add_option("--solver", a->solver, "auto, direct, gauss-seidel or bicgstab")
      ->check(CLI::IsMember({"auto", "direct", "gauss-seidel", "bicgstab"}))
      ->capture_default_str();
  cmd->add_option("-o,--output", a->output,
                  "Write the closed loop as a model (.yaml, .json, .gen, .dot)");
  add_output_options(*cmd, a->common);
  cmd->add_option("--dot", a->dot, "Write the closed loop as DOT, disabled transitions dashed");
  add_engine_options(*cmd, a->engine, false);
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_synthesize(*a); });
}

}  // namespace musel::cli
