// musel compare: several closed loops of one plant side by side.
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/io/results_json.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/measure/measure.hpp"
#include "musel/synth/supervisor.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel::cli {

namespace {
struct compare_args {
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  std::vector<std::filesystem::path> supervisors;
  std::string convention = "redistribute";
  bool open_loop = false;
  bool optimal = false;
  bool paper = false;
  double tolerance = 1e-9;
  common_options common;
};

void run_compare(const compare_args& a) {
  const convention conv = parse_convention(a.convention);
  automaton plant = load_plant(a.model, a.costs, a.common);
  if (plant.initial() == no_state)
    throw model_error(a.model.string() + ": the plant has no initial state");
  std::vector<compared_loop> loops;
  auto add = [&](std::string name, std::string kind, std::string file, closed_loop cl) {
    loops.push_back({std::move(name), std::move(kind), std::move(file), std::move(cl), {}});
  };
  if (a.open_loop) add("plant", "plant", "", apply(plant, permissive(plant), conv));
  for (const auto& file : a.supervisors) {
    supervisor s = read_supervisor(plant, file);
    const bool feedback = std::holds_alternative<state_feedback>(s);
    std::string name = file.stem().string();
    if (!feedback && !std::get<automaton>(s).name().empty()) name = std::get<automaton>(s).name();
    add(name, feedback ? "state feedback" : "automaton", file.string(), apply(plant, s, conv));
  }
  for (auto [flag, rule] :
       {std::pair{a.optimal, synthesis_rule::optimal}, std::pair{a.paper, synthesis_rule::paper}}) {
    if (!flag) continue;
    synthesis_options o;
    o.rule = rule;
    o.conv = conv;
    synthesis_result r = synthesize(plant, o);
    add(to_string(rule), "synthesized", "", apply(plant, r.policy, conv));
  }
  if (loops.empty())
    throw usage_error(
        "nothing to compare: give supervisor files, --open-loop, --optimal or --paper");
  const loop_comparison c = compare_loops(std::move(loops), a.tolerance);
  const std::vector<compared_loop>& entries = c.loops;
  const auto& d = c.pairs;
  const std::size_t k = entries.size();

  if (a.common.json) {
    nlohmann::json j = comparison_to_json(c);
    j["model"] = a.model.string();
    j["convention"] = to_string(conv);
    j["tolerance"] = a.tolerance;
    print_json(j);
    return;
  }
  std::size_t width = 10;
  for (const auto& e : entries) width = std::max(width, e.name.size());
  std::cout << fmt::format("{}: convention {}\n\n",
                           plant.name().empty() ? a.model.string() : plant.name(), to_string(conv));
  std::cout << fmt::format("{:<{}}  {:<14}  {:>8}  {:>8}  {:>18}\n", "supervisor", width, "kind",
                           "states", "disabled",
                           fmt::format("mu({})", plant.state_name(plant.initial())));
  for (const auto& e : entries)
    std::cout << fmt::format("{:<{}}  {:<14}  {:>8}  {:>8}  {:>18.12g}\n", e.name, width, e.kind,
                             e.cl.loop.num_states(), e.cl.disabled.size(),
                             e.mu[e.cl.loop.initial()]);
  if (k < 2) return;
  std::cout << "\ndominance: 'yes' when the row's mu is at least the column's after every string "
               "both allow\n";
  std::cout << fmt::format("{:<{}}", "", width);
  for (const auto& e : entries) std::cout << fmt::format("  {:>{}}", e.name, width);
  std::cout << '\n';
  for (std::size_t x = 0; x < k; ++x) {
    std::cout << fmt::format("{:<{}}", entries[x].name, width);
    for (std::size_t y = 0; y < k; ++y)
      std::cout << fmt::format("  {:>{}}", x == y ? "-" : (d[x][y].first_dominates ? "yes" : "no"),
                               width);
    std::cout << '\n';
  }
}
}  // namespace

void register_compare(CLI::App& app) {
  auto a = std::make_shared<compare_args>();
  CLI::App* cmd = app.add_subcommand("compare", "Compare the closed loops of several supervisors");
  cmd->add_option("model", a->model, "Model file of the plant (.yaml, .json, .gen)")->required();
  cmd->add_option("supervisors", a->supervisors,
                  "Supervisors: model files (run beside the plant) or policy JSON from "
                  "'musel synthesize --json'");
  add_costs_options(*cmd, a->costs, a->common,
                    "CSV of event costs state,event,cost (overrides the model's)");
  add_convention_option(*cmd, a->convention, "redistribute or selfloop");
  cmd->add_flag("--open-loop", a->open_loop, "Include the unsupervised plant");
  cmd->add_flag("--optimal", a->optimal, "Include the optimal supervisor (synthesised)");
  cmd->add_flag("--paper", a->paper, "Include the paper's supervisor (synthesised)");
  add_real_option(*cmd, "--tolerance", a->tolerance, "Slack of the dominance test", {0.0, 1.0})
      ->capture_default_str();
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_compare(*a); });
}

}  // namespace musel::cli
