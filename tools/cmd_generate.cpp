// musel generate chain / random: the seeded plants of the benchmarks, written to a file, so that
// the figures of bench/README.md can be reproduced from the command line.
#include <fmt/format.h>

#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/generate/generate.hpp"
#include "musel/io/results_json.hpp"

namespace musel::cli {

namespace {

enum class family { chain, synthesis };

struct generate_args {
  family kind = family::chain;
  std::size_t states = 0;
  std::size_t successors = 10;
  double cost_lo = 0.90;
  double cost_hi = 0.99;
  double controllable_fraction = 0.0;
  std::uint64_t seed = 2024;
  std::filesystem::path output;
  common_options common;
};

void run_generate(const generate_args& a) {
  if (a.cost_lo > a.cost_hi)
    throw usage_error(fmt::format("--cost-lo {} is above --cost-hi {}", a.cost_lo, a.cost_hi));
  const automaton g = a.kind == family::chain
                          ? random_chain(a.states, a.successors, a.cost_lo, a.cost_hi,
                                         a.controllable_fraction, a.seed)
                          : random_synthesis_plant(a.states, a.successors, a.cost_lo, a.cost_hi,
                                                   a.controllable_fraction, a.seed);
  write_output(g, a.output, a.common);
  if (a.common.json) {
    nlohmann::json j = automaton_summary_json(g);
    j["seed"] = a.seed;
    j["output"] = a.output.string();
    print_json(j);
    return;
  }
  std::cout << fmt::format(
      "{}: {} states, {} transitions, {} events ({} controllable), seed {}\n", g.name(),
      g.num_states(), g.num_transitions(), g.events().size(),
      [&] {
        std::size_t c = 0;
        for (event_id e = 0; e < g.events().size(); ++e) c += g.events().controllable(e);
        return c;
      }(),
      a.seed);
  std::cout << fmt::format("written to {}\n", a.output.string());
}

void add_family(CLI::App& parent, family kind, const std::string& name, const std::string& help,
                double controllable_default) {
  auto a = std::make_shared<generate_args>();
  a->kind = kind;
  a->controllable_fraction = controllable_default;
  CLI::App* cmd = parent.add_subcommand(name, help);
  add_whole_option(*cmd, "--states", a->states, "Number of states", 1, 4294967294)->required();
  add_whole_option(*cmd, "--successors", a->successors,
                   "Distinct random successors of every state (at most the number of states)", 1,
                   1000000)
      ->capture_default_str();
  add_real_option(*cmd, "--cost-lo", a->cost_lo, "Smallest total cost T(q) of a state",
                  {0.0, 1.0, false, true})
      ->capture_default_str();
  add_real_option(*cmd, "--cost-hi", a->cost_hi, "Largest total cost T(q) of a state",
                  {0.0, 1.0, false, true})
      ->capture_default_str();
  add_real_option(*cmd, "--controllable-fraction", a->controllable_fraction,
                  "Share of every state's events that are controllable (the first ones)",
                  {0.0, 1.0})
      ->capture_default_str();
  add_whole_option(*cmd, "--seed", a->seed, "Seed of the generator", 0,
                   std::numeric_limits<std::uint64_t>::max())
      ->capture_default_str();
  cmd->add_option("-o,--output", a->output, "Output file (.mbp, .yaml, .yml, .json, .gen, .dot)")
      ->required();
  add_output_options(*cmd, a->common);
  add_common_options(*cmd, a->common);
  cmd->callback([a] { run_generate(*a); });
}

}  // namespace

void register_generate(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand(
      "generate", "Write a seeded random plant of the benchmarks (chain or random)");
  cmd->require_subcommand(1);
  add_family(*cmd, family::chain, "chain",
             "The measure benchmark's chain: every state has --successors distinct random "
             "successors, T(q) uniform in [--cost-lo, --cost-hi], chi uniform in [0, 1]",
             0.0);
  add_family(*cmd, family::synthesis, "random",
             "The synthesis benchmark's plant: the chain with chi uniform in [-1, 1] and the "
             "first --controllable-fraction of every state's events controllable",
             0.5);
}

}  // namespace musel::cli
