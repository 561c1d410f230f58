// musel info / compose / supcon / convert: model files and the classic DES operations.
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "engine_petsc.hpp"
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
    std::cout << fmt::format(", initial '{}'", printable(g.state_name(g.initial())));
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
  automaton plant = load_plant(m, a.costs, a.common);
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
  // The JSON has the names as they are (JSON escapes control characters); text gets printable.
  auto shown = [](const std::vector<std::string>& names) {
    std::vector<std::string> out;
    for (const auto& n : names) out.push_back(printable(n));
    return out;
  };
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
  std::cout << fmt::format("model '{}' ({})\n", printable(m.name), printable(a.model.string()));
  for (const auto& c : m.components)
    print_summary_line(fmt::format("  component '{}'", printable(c.name())), c);
  print_summary_line("plant", plant);
  std::cout << fmt::format("  accessible {}, coaccessible {}, trim {}\n", n_acc, n_coacc, n_trim);
  std::cout << fmt::format("  controllable events ({}): {}\n", controllable.size(),
                           fmt::join(shown(controllable), " "));
  std::cout << fmt::format("  uncontrollable events ({}): {}\n", uncontrollable.size(),
                           fmt::join(shown(uncontrollable), " "));
  if (tau)
    std::cout << fmt::format("  event costs: yes, largest row sum {:.6g}\n", *tau);
  else
    std::cout << "  event costs: none (give them in the model's costs: list or with --costs)\n";
}

struct compose_args {
  std::vector<std::filesystem::path> files;
  std::optional<std::filesystem::path> output;
  bool no_names = false;
  std::string engine = "local";
  common_options common;
};

void run_compose(const compose_args& a) {
  check_output(a.output, a.files, a.common);
  std::vector<automaton> parts = components_of(a.files);
  if (a.engine == "mpi") {
    // Every rank has read the components; the product is explored on all of them.
    std::optional<mpi_compose_summary> s =
        compose_on_mpi(parts, a.output, a.common.max_states, a.common);
    if (!s) return;
    if (a.common.json) {
      nlohmann::json j = {{"states", s->states},        {"transitions", s->transitions},
                          {"components", parts.size()}, {"ranks", s->ranks},
                          {"rounds", s->rounds},        {"seconds", s->seconds}};
      if (a.output) j["output"] = a.output->string();
      print_json(j);
      return;
    }
    std::cout << fmt::format(
        "composition of {} automata on {} ranks: {} states, {} transitions ({} rounds, {:.3g} s, "
        "at most {} states on one rank)\n",
        parts.size(), s->ranks, s->states, s->transitions, s->rounds, s->seconds,
        s->largest_rank_states);
    if (a.output) std::cout << fmt::format("written to {}\n", a.output->string());
    return;
  }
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
  if (a.output) write_output(c.plant, *a.output, a.common);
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
  check_output(a.output, {a.plant, a.spec}, a.common);
  automaton plant = load_structure(a.plant, &a.common);
  automaton spec = load_structure(a.spec, &a.common);
  if (const std::string m = controllability_mismatch(plant, spec); !m.empty())
    throw model_error(
        fmt::format("{} (plant), {} (specification): {}", a.plant.string(), a.spec.string(), m));
  supcon_result r = [&] {
    try {
      return supcon(plant, spec);
    } catch (const model_error& e) {
      // Name both files: "event 'x' is uncontrollable in the specification" alone does not say
      // which files to compare.
      throw model_error(fmt::format(
          "{} (plant), {} (specification): {}", a.plant.string(), a.spec.string(),
          std::string_view(e.what()).starts_with("supcon: ") ? e.what() + 8 : e.what()));
    }
  }();
  // Empty: one error that says why, and nothing written (an empty supervisor file would only
  // fail later, where it is used).
  if (r.supervisor.num_states() == 0)
    throw model_error(fmt::format(
        "{} (plant), {} (specification): no supervisor exists (the "
        "supremal controllable sublanguage is empty): {}{}",
        a.plant.string(), a.spec.string(), r.why_empty,
        a.output ? fmt::format("; {} not written", a.output->string()) : std::string()));
  if (a.output) write_output(r.supervisor, *a.output, a.common);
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
}

struct convert_args {
  std::filesystem::path input;
  std::filesystem::path output;
  std::optional<std::filesystem::path> costs;
  common_options common;
};

void run_convert(const convert_args& a) {
  check_output(a.output, inputs_of(a.input, a.costs), a.common);
  automaton plant = load_plant(a.input, a.costs, a.common);
  write_output(plant, a.output, a.common);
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
  cmd->add_option("model", a->model, "Model file (.yaml, .json, .gen, .mbp)")->required();
  add_costs_options(*cmd, a->costs, a->common, "CSV of event costs state,event,cost");
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_info(*a); });
}

void register_compose(CLI::App& app) {
  auto a = std::make_shared<compose_args>();
  CLI::App* cmd = app.add_subcommand(
      "compose", "Synchronous composition of every automaton of every file given");
  cmd->add_option("files", a->files, "Model files")->required();
  cmd->add_option("-o,--output", a->output, "Write the result (.yaml, .json, .gen, .dot, .mbp)");
  cmd->add_flag("--no-names", a->no_names, "Do not name product states (large products)");
  cmd->add_option("--engine", a->engine,
                  "local (this machine) or mpi (explored on the ranks of mpirun -n N, no state "
                  "names; -o PLANT.mbp is written by every rank with MPI-IO; docs/scale.md)")
      ->check(CLI::IsMember({"local", "mpi"}))
      ->capture_default_str();
  add_output_options(*cmd, a->common);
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
  cmd->add_option("-o,--output", a->output,
                  "Write the supervisor (.yaml, .json, .gen, .dot, .mbp)");
  add_output_options(*cmd, a->common);
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_supcon(*a); });
}

void register_convert(CLI::App& app) {
  auto a = std::make_shared<convert_args>();
  CLI::App* cmd = app.add_subcommand(
      "convert", "Convert a model between .yaml, .json, .gen, .dot and .mbp (by extension)");
  cmd->add_option("input", a->input, "Model file (a multi-component model is composed)")
      ->required();
  cmd->add_option("output", a->output, "Output file (.yaml, .yml, .json, .gen, .dot, .mbp)")
      ->required();
  add_costs_options(*cmd, a->costs, a->common, "CSV of event costs to include");
  add_output_options(*cmd, a->common);
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_convert(*a); });
}

}  // namespace musel::cli
