// musel info / compose / supcon / convert: model files and the classic DES operations.
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/compose/compose.hpp"
#include "musel/compose/reachability.hpp"
#include "musel/io/results_json.hpp"
#include "musel/measure/measure.hpp"
#include "musel/supcon/supcon.hpp"
#include "progress.hpp"

namespace musel::cli {

namespace {

void print_summary_line(const std::string& what, const automaton& g) {
  std::cout << fmt::format("{}: {} states, {} transitions, {} events, {} marked", what,
                           g.num_states(), g.num_transitions(), g.alphabet().size(),
                           g.num_marked());
  if (g.initial() != no_state)
    std::cout << fmt::format(", initial '{}'", g.state_name(g.initial()));
  std::cout << '\n';
}

/// All automata of all files, as one list (each file's components keep their event table).
std::vector<automaton> components_of(const std::vector<std::filesystem::path>& files) {
  std::vector<automaton> all;
  for (const auto& f : files) {
    model m = read_model(f);
    for (auto& c : m.components) all.push_back(std::move(c));
  }
  return all;
}

struct info_args {
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  common_options common;
};

void run_info(const info_args& a) {
  model m = read_model(a.model);
  automaton plant = plant_of(m, a.model, &a.common);
  if (a.costs) apply_costs(plant, read_costs_csv(*a.costs));
  const auto acc = accessible_states(plant);
  const auto coacc = coaccessible_states(plant);
  std::size_t n_acc = 0, n_coacc = 0, n_trim = 0;
  for (std::size_t s = 0; s < plant.num_states(); ++s) {
    n_acc += acc[s];
    n_coacc += coacc[s];
    n_trim += acc[s] && coacc[s];
  }
  std::vector<std::string> controllable, uncontrollable;
  for (event_id e : plant.alphabet())
    (plant.events().controllable(e) ? controllable : uncontrollable)
        .push_back(plant.events().name(e));
  std::optional<double> tau;
  if (plant.has_costs()) {
    validate_costs(plant);
    auto totals = total_costs(plant);
    tau = totals.empty() ? 0.0 : *std::max_element(totals.begin(), totals.end());
  }
  if (a.common.json) {
    nlohmann::json j = automaton_summary_json(plant);
    j["model"] = a.model.string();
    j["components"] = nlohmann::json::array();
    for (const auto& c : m.components) j["components"].push_back(automaton_summary_json(c));
    j["controllable"] = controllable;
    j["uncontrollable"] = uncontrollable;
    j["accessible"] = n_acc;
    j["coaccessible"] = n_coacc;
    j["trim"] = n_trim;
    j["max_row_sum"] = tau ? nlohmann::json(*tau) : nlohmann::json(nullptr);
    print_json(j);
    return;
  }
  std::cout << fmt::format("model '{}' ({})\n", m.name, a.model.string());
  for (const auto& c : m.components)
    print_summary_line(fmt::format("  component '{}'", c.name()), c);
  print_summary_line("plant", plant);
  std::cout << fmt::format("  accessible {}, coaccessible {}, trim {}\n", n_acc, n_coacc, n_trim);
  std::cout << fmt::format("  controllable events ({}): {}\n", controllable.size(),
                           fmt::join(controllable, " "));
  std::cout << fmt::format("  uncontrollable events ({}): {}\n", uncontrollable.size(),
                           fmt::join(uncontrollable, " "));
  if (tau)
    std::cout << fmt::format("  event costs: yes, largest row sum {:.6g}\n", *tau);
  else
    std::cout << "  event costs: none (give them in the model's costs: list or with --costs)\n";
}

struct compose_args {
  std::vector<std::filesystem::path> files;
  std::optional<std::filesystem::path> output;
  bool no_names = false;
  common_options common;
};

void run_compose(const compose_args& a) {
  std::vector<automaton> parts = components_of(a.files);
  std::vector<const automaton*> ptrs;
  for (const auto& p : parts) ptrs.push_back(&p);
  std::string why;
  compose_options options = command_compose_options(a.common, ptrs, &why);
  options.name_states = !a.no_names;
  terminal_progress progress("compose", !a.common.quiet);
  options.on_progress = [&](std::size_t explored, std::size_t found) {
    progress.count(explored, 0, "states explored", fmt::format("{} found", short_count(found)));
  };
  composition c;
  try {
    c = compose(ptrs, options);
  } catch (const compose_limit_error& e) {
    throw model_error(fmt::format("{}{}", e.what(), why.empty() ? "" : " (" + why + ")"));
  }
  progress.clear();
  if (a.output) write_output(c.plant, *a.output);
  if (a.common.json) {
    nlohmann::json j = automaton_summary_json(c.plant);
    j["components"] = parts.size();
    if (a.output) j["output"] = a.output->string();
    print_json(j);
    return;
  }
  print_summary_line(fmt::format("composition of {} automata", parts.size()), c.plant);
  if (a.output) std::cout << fmt::format("written to {}\n", a.output->string());
}

struct supcon_args {
  std::filesystem::path plant;
  std::filesystem::path spec;
  std::optional<std::filesystem::path> output;
  common_options common;
};

void run_supcon(const supcon_args& a) {
  automaton plant = plant_of(read_model(a.plant), a.plant, &a.common);
  automaton spec = plant_of(read_model(a.spec), a.spec, &a.common);
  supcon_result r = supcon(plant, spec);
  if (r.supervisor.num_states() == 0)
    warn(a.common, "the supremal controllable sublanguage is empty: no supervisor exists");
  if (a.output) write_output(r.supervisor, *a.output);
  if (a.common.json) {
    nlohmann::json j = automaton_summary_json(r.supervisor);
    j["plant"] = automaton_summary_json(plant);
    j["spec"] = automaton_summary_json(spec);
    if (a.output) j["output"] = a.output->string();
    print_json(j);
  } else {
    print_summary_line("plant", plant);
    print_summary_line("specification", spec);
    print_summary_line("supervisor", r.supervisor);
    if (a.output) std::cout << fmt::format("written to {}\n", a.output->string());
  }
  if (r.supervisor.num_states() == 0) throw model_error("no supervisor: supcon is empty");
}

struct convert_args {
  std::filesystem::path input;
  std::filesystem::path output;
  std::optional<std::filesystem::path> costs;
  common_options common;
};

void run_convert(const convert_args& a) {
  automaton plant = load_plant(a.input, a.costs, &a.common);
  write_output(plant, a.output);
  if (a.common.json) {
    nlohmann::json j = automaton_summary_json(plant);
    j["output"] = a.output.string();
    print_json(j);
  } else {
    print_summary_line(fmt::format("{} -> {}", a.input.string(), a.output.string()), plant);
  }
}

}  // namespace

void register_info(CLI::App& app) {
  auto a = std::make_shared<info_args>();
  CLI::App* cmd = app.add_subcommand("info", "Describe a model: components, plant, events, costs");
  cmd->add_option("model", a->model, "Model file (.yaml, .json, .gen)")->required();
  cmd->add_option("--costs", a->costs, "CSV of event costs state,event,cost");
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_info(*a); });
}

void register_compose(CLI::App& app) {
  auto a = std::make_shared<compose_args>();
  CLI::App* cmd = app.add_subcommand(
      "compose", "Synchronous composition of every automaton of every file given");
  cmd->add_option("files", a->files, "Model files")->required();
  cmd->add_option("-o,--output", a->output, "Write the result (.yaml, .json, .gen, .dot)");
  cmd->add_flag("--no-names", a->no_names, "Do not name product states (large products)");
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_compose(*a); });
}

void register_supcon(CLI::App& app) {
  auto a = std::make_shared<supcon_args>();
  CLI::App* cmd = app.add_subcommand(
      "supcon", "Supremal controllable nonblocking supervisor of a specification");
  cmd->add_option("plant", a->plant, "Plant model file (components are composed)")->required();
  cmd->add_option("spec", a->spec, "Specification model file (components are composed)")
      ->required();
  cmd->add_option("-o,--output", a->output, "Write the supervisor (.yaml, .json, .gen, .dot)");
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_supcon(*a); });
}

void register_convert(CLI::App& app) {
  auto a = std::make_shared<convert_args>();
  CLI::App* cmd = app.add_subcommand(
      "convert", "Convert a model between .yaml, .json, .gen and .dot (by extension)");
  cmd->add_option("input", a->input, "Model file (a multi-component model is composed)")
      ->required();
  cmd->add_option("output", a->output, "Output file (.yaml, .yml, .json, .gen, .dot)")->required();
  cmd->add_option("--costs", a->costs, "CSV of event costs to include");
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_convert(*a); });
}

}  // namespace musel::cli
