// musel export: a plant, a closed loop or a decision process for other tools (PRISM, Storm).
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/io/dot.hpp"
#include "musel/io/prism.hpp"
#include "musel/io/supervisor_file.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel::cli {

namespace {
struct export_args {
  std::filesystem::path model;
  std::optional<std::filesystem::path> costs;
  std::string format = "prism";
  std::filesystem::path output;
  std::optional<std::filesystem::path> supervisor_file;
  bool mdp = false;
  std::string convention = "redistribute";
  bool single = false;
  bool allow_deadlock = false;
  std::size_t max_choices = 4096;
  bool split_rewards = false;
  common_options common;
};

void run_export(const export_args& a) {
  const convention conv = parse_convention(a.convention);
  if (a.mdp && a.supervisor_file)
    throw usage_error("--mdp exports the plant's decision process; it takes no --supervisor");
  if (a.mdp && a.format != "prism") throw usage_error("--mdp needs --format prism");
  if (!a.mdp && (a.single || a.allow_deadlock))
    throw usage_error("--single and --allow-deadlock shape the decision process of --mdp");
  // The PRISM files are PREFIX.tra and so on: the prefix itself is checked, as the other
  // formats' file.
  check_output(a.output, inputs_of(a.model, a.costs, a.supervisor_file), a.common);
  automaton plant = load_plant(a.model, a.costs, a.common);

  std::optional<closed_loop> cl;
  if (a.supervisor_file) cl = apply(plant, read_supervisor(plant, *a.supervisor_file), conv);
  const automaton& chain = cl ? cl->loop : plant;

  std::vector<std::filesystem::path> written;
  prism_model pm;
  std::string property;
  if (a.format == "prism") {
    std::filesystem::path prefix = a.output;
    const std::string ext = prefix.extension().string();
    if (ext == ".tra" || ext == ".pm" || ext == ".nm") prefix.replace_extension();
    if (a.mdp) {
      prism_mdp_options o;
      o.conv = conv;
      o.single = a.single;
      o.allow_deadlock = a.allow_deadlock;
      o.max_choices = a.max_choices;
      pm = write_prism_mdp(plant, o, prefix, a.split_rewards, &written);
      property = "Rmax=? [ F \"sink\" ]";
    } else {
      pm = write_prism_dtmc(chain, prefix, a.split_rewards, &written);
      property = "R=? [ F \"sink\" ]";
    }
  } else {
    if (a.format == "dot" && cl) {
      write_file_atomically(a.output, closed_loop_dot(plant, *cl));
    } else {
      std::filesystem::path out = a.output;
      if (out.extension().empty()) out += "." + a.format;
      if (out.extension() != "." + a.format && !(a.format == "yaml" && out.extension() == ".yml"))
        throw usage_error(fmt::format("--format {} does not match the extension of '{}'", a.format,
                                      out.string()));
      write_output(chain, out, a.common);
      written.push_back(out);
    }
    if (written.empty()) written.push_back(a.output);
  }

  if (a.common.json) {
    nlohmann::json j;
    j["model"] = a.model.string();
    j["format"] = a.format;
    j["what"] = a.mdp ? "decision process" : (cl ? "closed loop" : "plant");
    j["convention"] = (a.mdp || cl) ? nlohmann::json(to_string(conv)) : nlohmann::json(nullptr);
    j["files"] = nlohmann::json::array();
    for (const auto& f : written) j["files"].push_back(f.string());
    if (a.format == "prism") {
      j["states"] = pm.states;
      j["choices"] = pm.choices;
      j["transitions"] = pm.transitions;
      j["sink"] = pm.states - 1;
      j["property"] = property;
      j["reward_shift"] = pm.reward_shift;
      j["unshifted_because"] = pm.unshifted_because.empty() ? nlohmann::json(nullptr)
                                                            : nlohmann::json(pm.unshifted_because);
    }
    print_json(j);
    return;
  }
  for (const auto& f : written) std::cout << "wrote " << f.string() << '\n';
  if (a.format == "prism") {
    std::cout << fmt::format(
        "{} states (state {} is the sink), {} transitions{}; "
        "mu is the value of {} with the state rewards (see docs/synthesis.md)\n",
        pm.states, pm.states - 1, pm.transitions,
        pm.mdp ? fmt::format(" in {} choices", pm.choices) : std::string(), property);
    if (!pm.unshifted_because.empty()) warn(a.common, pm.unshifted_because);
    if (pm.reward_shift > 0.0)
      std::cout << fmt::format(
          "the rewards are chi(q) + c*(1 - T(q)) with c = {} (PRISM refuses negative rewards): "
          "mu = value - c\n",
          pm.reward_shift);
  }
}
}  // namespace

void register_export(CLI::App& app) {
  auto a = std::make_shared<export_args>();
  CLI::App* cmd = app.add_subcommand(
      "export", "Export a plant, closed loop or decision process (PRISM explicit files, ...)");
  cmd->add_option("model", a->model, "Model file (.yaml, .json, .gen)")->required();
  add_costs_options(*cmd, a->costs, a->common,
                    "CSV of event costs state,event,cost (overrides the model's)");
  cmd->add_option("--supervisor", a->supervisor_file,
                  "Export the closed loop of this supervisor (model file or policy JSON)");
  cmd->add_flag("--mdp", a->mdp, "Export the plant's decision process as an MDP (prism only)");
  add_convention_option(*cmd, a->convention, "redistribute or selfloop");
  cmd->add_flag("--single", a->single, "MDP: only choices with one controllable event enabled");
  cmd->add_flag("--allow-deadlock", a->allow_deadlock,
                "MDP: also the choice that disables everything at states without "
                "uncontrollable events");
  add_whole_option(*cmd, "--max-choices", a->max_choices, "MDP: most choices per state", 1,
                   1u << 20)
      ->capture_default_str();
  cmd->add_option("--format", a->format, "prism, yaml, json, gen or dot")
      ->check(CLI::IsMember({"prism", "yaml", "json", "gen", "dot"}))
      ->capture_default_str();
  cmd->add_option("-o,--output", a->output,
                  "Output file (for prism: the prefix of .tra, .lab, .srew and .pm/.nm)")
      ->required();
  add_output_options(*cmd, a->common);
  cmd->add_flag("--split-rewards", a->split_rewards,
                "prism: also write χ⁺ and χ⁻ as .pos.srew and .neg.srew");
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_export(*a); });
}

}  // namespace musel::cli
