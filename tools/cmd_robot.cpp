// musel simulate / evaluate: the robot scenario of Section V of the paper — the mission
// simulator with a supervisor in the loop, and Table III / Figure 5 over common random numbers
// (the experiment pipeline, robot/experiment/).
#include <fmt/format.h>
#include <unistd.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/io/identification.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/io/traces.hpp"
#include "musel/robot/experiment/experiment.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "musel/supcon/supcon.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel::cli {

namespace {

// "NAME=FILE", or just FILE (named by its stem).
std::pair<std::string, std::filesystem::path> split_named(const std::string& text) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos) return {std::filesystem::path(text).stem().string(), text};
  if (eq == 0 || eq + 1 == text.size())
    throw usage_error(fmt::format("'{}': expected NAME=FILE or FILE", text));
  return {text.substr(0, eq), text.substr(eq + 1)};
}

// ---- simulate ------------------------------------------------------------------------------

struct simulate_args {
  std::filesystem::path scenario_file;
  std::filesystem::path model;
  std::optional<std::filesystem::path> supervisor_file;
  std::optional<std::filesystem::path> costs;
  std::optional<std::filesystem::path> trace;
  std::size_t missions = 400;
  std::uint64_t seed = 1;
  std::string convention = "redistribute";
  common_options common;
};

void run_simulate(const simulate_args& a) {
  std::vector<std::filesystem::path> inputs = inputs_of(a.model, a.costs, a.supervisor_file);
  inputs.push_back(a.scenario_file);
  check_output(a.trace, inputs, a.common);
  const automaton plant = load_plant(a.model, a.costs, a.common);
  simulator sim(read_scenario(a.scenario_file), plant);
  const convention conv = parse_convention(a.convention);
  const automaton& costed = plant;
  contender c;
  if (a.supervisor_file) {
    supervisor s = read_supervisor(plant, *a.supervisor_file);
    c = supervisor_contender(sim, costed, s, a.supervisor_file->stem().string(), conv);
  } else {
    c = null_contender(costed);
  }
  evaluation_options eo;
  eo.missions = a.missions;
  eo.seed = a.seed;
  evaluation ev = evaluate_supervisors(sim, {c}, eo);
  const run_result& r = ev.runs.front();
  if (a.trace) {
    write_file_atomically(
        *a.trace, traces_text(r, sim.events(),
                              {{"musel traces", "one mission per line"},
                               {"scenario", a.scenario_file.string()},
                               {"model", a.model.string()},
                               {"supervisor", a.supervisor_file ? a.supervisor_file->string()
                                                                : std::string("none (open plant)")},
                               {"missions", std::to_string(a.missions)},
                               {"seed", std::to_string(a.seed)}}));
  }
  if (a.common.json) {
    nlohmann::json j = statistics_to_json(ev.rows.front());
    j["scenario"] = a.scenario_file.string();
    j["model"] = a.model.string();
    j["seed"] = a.seed;
    j["convention"] = to_string(conv);
    j["unmodelled_events"] = unmodelled_to_json(sim, r);
    j["seconds"] = r.seconds;
    if (a.trace) j["trace"] = a.trace->string();
    print_json(j);
    return;
  }
  std::cout << table_text(ev);
  std::cout << unmodelled_text(sim, r);
  if (!a.common.quiet && isatty(STDERR_FILENO))
    std::cerr << fmt::format("musel: {} missions in {:.3f} s\n", a.missions, r.seconds);
  if (a.trace) std::cout << fmt::format("traces written to {}\n", a.trace->string());
}

// ---- evaluate ------------------------------------------------------------------------------

struct evaluate_args {
  std::filesystem::path scenario_file;
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  std::size_t identify_missions = 1200;
  std::optional<std::uint64_t> identify_seed;
  double theta = 0.01;
  std::vector<std::string> specs;
  std::vector<std::string> supervisors;
  bool no_null = false, no_paper = false, no_optimal = false;
  std::size_t missions = 400;
  std::uint64_t seed = 2004;
  std::string convention = "redistribute";
  std::optional<std::filesystem::path> figure;
  common_options common;
};

void run_evaluate(const evaluate_args& a) {
  check_output(a.figure, {a.model, a.scenario_file}, a.common);
  automaton plant = load_structure(a.model);  // its costs are identified, or --costs'
  simulator sim(read_scenario(a.scenario_file), plant);
  simulator_engine engine(sim);

  experiment_options o;
  o.conv = parse_convention(a.convention);
  if (a.costs) o.costed_plant = load_plant(a.model, a.costs, a.common);
  o.identify_missions = a.identify_missions;
  o.identify_seed = a.identify_seed.value_or(a.seed + 1);
  o.identify.theta = a.theta;
  if (a.no_null) o.null_name.reset();
  if (a.no_paper) o.paper_name.reset();
  if (a.no_optimal) o.optimal_name.reset();
  std::vector<std::string> spec_files;
  for (const auto& text : a.specs) {
    auto [name, file] = split_named(text);
    automaton spec = load_structure(file);
    if (const std::string m = controllability_mismatch(plant, spec); !m.empty())
      throw model_error(
          fmt::format("{} (plant), {} (specification): {}", a.model.string(), file.string(), m));
    o.specs.emplace_back(name, std::move(spec));
    spec_files.push_back(file.string());
  }
  for (const auto& text : a.supervisors) {
    auto [name, file] = split_named(text);
    o.supervisors.emplace_back(name, read_supervisor(plant, file));
  }
  if (!o.null_name && o.specs.empty() && o.supervisors.empty() && !o.paper_name && !o.optimal_name)
    throw usage_error("nothing to evaluate: every contender was left out");
  o.evaluate_missions = a.missions;
  o.seed = a.seed;
  const experiment_plan plan = plan_experiment(engine, o);

  nlohmann::json j;
  if (a.costs) j["costs"] = a.costs->string();
  if (plan.id) {
    const identification& id = *plan.id;
    j["identification"] = identification_to_json(id, false);
    j["identification"]["seed"] = o.identify_seed;
    if (!a.common.json)
      std::cout << fmt::format(
          "identified the costs from {} open-plant missions (seed {}): {} events, {} of {} "
          "states visited, fewest visits {}, {} unmodelled events\n",
          id.missions, o.identify_seed, id.events, plant.num_states() - id.unvisited.size(),
          plant.num_states(), id.min_visits(), id.unmodelled.size());
  }
  nlohmann::json sizes = nlohmann::json::object();
  if (o.null_name) sizes[*o.null_name] = plant.num_states();
  for (std::size_t i = 0; i < o.specs.size(); ++i) {
    const automaton& s = plan.supcon[i].supervisor;
    sizes[o.specs[i].first] = s.num_states();
    if (!a.common.json)
      std::cout << fmt::format("{}: supcon of {} has {} states, {} transitions\n", o.specs[i].first,
                               spec_files[i], s.num_states(), s.num_transitions());
  }
  nlohmann::json synth = nlohmann::json::object();
  auto synthesised = [&](const std::optional<synthesis_result>& r, const std::string& name) {
    if (!r) return;
    nlohmann::json mus = nlohmann::json::array();
    for (const auto& it : r->iterations) mus.push_back(it.mu_initial);
    synth[name] = {{"rule", to_string(r->rule)},
                   {"iterations", r->iterations.size()},
                   {"mu_initial", mus},
                   {"converged", r->converged},
                   {"certificate", r->certificate}};
    if (!a.common.json) {
      std::string row;
      for (const auto& it : r->iterations) row += fmt::format(" {:.4f}", it.mu_initial);
      std::cout << fmt::format("{} ({} rule): mu(initial) by iteration:{}\n", name,
                               to_string(r->rule), row);
    }
    for (const auto& w : r->warnings) warn(a.common, name + ": " + w);
  };
  if (o.paper_name) synthesised(plan.paper_rule, *o.paper_name);
  if (o.optimal_name) synthesised(plan.optimal_rule, *o.optimal_name);

  evaluation ev = evaluate_plan(engine, plan, o);
  if (a.figure) write_file_atomically(*a.figure, cumulative_csv(ev));

  if (a.common.json) {
    j["scenario"] = a.scenario_file.string();
    j["model"] = a.model.string();
    j["missions"] = ev.missions;
    j["seed"] = ev.seed;
    j["convention"] = to_string(o.conv);
    j["synthesis"] = synth;
    j["supervisor_states"] = sizes;
    nlohmann::json rows = nlohmann::json::array();
    for (std::size_t i = 0; i < ev.rows.size(); ++i) {
      nlohmann::json row = statistics_to_json(ev.rows[i]);
      row["unmodelled_events"] = unmodelled_to_json(sim, ev.runs[i]);
      rows.push_back(row);
    }
    j["rows"] = rows;
    j["seconds"] = ev.seconds;
    if (a.figure) j["figure"] = a.figure->string();
    print_json(j);
    return;
  }
  std::cout << fmt::format("\nTable III ({} convention):\n", to_string(o.conv)) << table_text(ev);
  for (const auto& r : ev.runs) std::cout << unmodelled_text(sim, r);
  if (!a.common.quiet && isatty(STDERR_FILENO))
    std::cerr << fmt::format("musel: {} contenders x {} missions in {:.3f} s\n", ev.rows.size(),
                             ev.missions, ev.seconds);
  if (a.figure) std::cout << fmt::format("Figure 5 series written to {}\n", a.figure->string());
}

}  // namespace

void register_simulate(CLI::App& app) {
  auto a = std::make_shared<simulate_args>();
  CLI::App* cmd =
      app.add_subcommand("simulate", "Run missions of a scenario with a supervisor in the loop");
  cmd->add_option("scenario", a->scenario_file, "Scenario file (docs/scenario-format.md)")
      ->required();
  cmd->add_option("model", a->model, "Plant model the events are reported to")->required();
  cmd->add_option("--supervisor", a->supervisor_file,
                  "Policy JSON (musel synthesize) or supervisor model; default: the open plant");
  add_costs_options(*cmd, a->costs, a->common,
                    "Event costs CSV, to report mu at the initial state");
  add_convention_option(*cmd, a->convention, "redistribute or selfloop (for mu)");
  add_whole_option(*cmd, "--missions", a->missions, "Number of missions", 1, 10000000)
      ->capture_default_str();
  add_whole_option(*cmd, "--seed", a->seed, "Seed of the random streams", 0,
                   std::numeric_limits<std::uint64_t>::max())
      ->capture_default_str();
  cmd->add_option("--trace", a->trace, "Write the event traces, one mission per line");
  add_output_options(*cmd, a->common, false);
  add_common_options(*cmd, a->common);
  cmd->callback([a] { run_simulate(*a); });
}

void register_evaluate(CLI::App& app) {
  auto a = std::make_shared<evaluate_args>();
  CLI::App* cmd = app.add_subcommand(
      "evaluate",
      "Table III: the open plant, supcon supervisors and synthesised ones over the same missions");
  cmd->add_option("scenario", a->scenario_file, "Scenario file (docs/scenario-format.md)")
      ->required();
  cmd->add_option("model", a->model, "Plant model")->required();
  add_costs_options(*cmd, a->costs, a->common,
                    "Event costs CSV (default: identify them from open-plant missions)");
  add_whole_option(*cmd, "--identify-missions", a->identify_missions,
                   "Open-plant missions for the identification", 1, 10000000)
      ->capture_default_str();
  add_whole_option(*cmd, "--identify-seed", a->identify_seed,
                   "Seed of the identification missions (default: --seed + 1)", 0,
                   std::numeric_limits<std::uint64_t>::max());
  add_real_option(*cmd, "--theta", a->theta, "Residue of the identification",
                  {0.0, 1.0, false, true})
      ->capture_default_str();
  cmd->add_option("--spec", a->specs, "NAME=SPEC.yaml: the supcon supervisor of a specification");
  cmd->add_option("--supervisor", a->supervisors, "NAME=FILE: a policy JSON or supervisor model");
  cmd->add_flag("--no-null", a->no_null, "Leave out the open plant G");
  cmd->add_flag("--no-paper", a->no_paper, "Leave out S* (the paper's rule)");
  cmd->add_flag("--no-optimal", a->no_optimal, "Leave out the exact optimum");
  add_convention_option(*cmd, a->convention, "redistribute or selfloop");
  add_whole_option(*cmd, "--missions", a->missions, "Missions per contender", 1, 10000000)
      ->capture_default_str();
  add_whole_option(*cmd, "--seed", a->seed, "Seed of the evaluation missions", 0,
                   std::numeric_limits<std::uint64_t>::max())
      ->capture_default_str();
  cmd->add_option("--figure", a->figure, "Write Figure 5 (cumulative performance) as CSV");
  add_output_options(*cmd, a->common, false);
  add_common_options(*cmd, a->common);
  cmd->callback([a] { run_evaluate(*a); });
}

}  // namespace musel::cli
