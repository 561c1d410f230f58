// musel identify: event costs estimated from traces, with visits, Hoeffding accuracy and
// unmodelled events (docs/identify.md).
#include <fmt/format.h>

#include <algorithm>
#include <iostream>

#include "commands.hpp"
#include "common.hpp"
#include "musel/identify/identify.hpp"
#include "musel/io/identification.hpp"
#include "musel/io/model_file.hpp"
#include "musel/io/traces.hpp"
#include "musel/measure/measure.hpp"

namespace musel::cli {

namespace {

// "STATE:EVENT" (split at the last colon: state names of composed plants contain '|').
std::pair<std::string, std::string> split_entry(const std::string& text) {
  const std::size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == text.size())
    throw usage_error(fmt::format("--track '{}': expected STATE:EVENT", text));
  return {text.substr(0, colon), text.substr(colon + 1)};
}

void print_identification(const identification& id, const identify_options& o) {
  const automaton& g = id.plant;
  std::cout << fmt::format(
      "replayed {} missions, {} events ({} restarts from the initial state); theta {}\n",
      id.missions, id.events, id.resyncs, id.theta);
  std::cout << fmt::format(
      "visited {} of {} states ({} with the fallback costs '{}'); fewest "
      "visits {}",
      g.num_states() - id.unvisited.size(), g.num_states(), id.unvisited.size(),
      to_string(o.fallback), id.min_visits());
  if (id.min_visits()) std::cout << " (" << accuracy_phrase(id) << ")";
  std::cout << '\n';
  const std::size_t need = hoeffding_visits(0.02, o.alpha);
  std::size_t below = 0;
  for (state_id q = 0; q < g.num_states(); ++q) below += id.visits[q] < need;
  std::cout << fmt::format("{} states have fewer than the {} visits that give accuracy 0.02\n",
                           below, need);
  std::vector<state_id> order(g.num_states());
  for (state_id q = 0; q < g.num_states(); ++q) order[q] = q;
  std::stable_sort(order.begin(), order.end(),
                   [&](state_id a, state_id b) { return id.visits[a] > id.visits[b]; });
  std::cout << "\nvisits per state (most visited first), Hoeffding accuracy (none: too few visits "
               "for a bound below 1):\n";
  for (state_id q : order) {
    if (id.visits[q] == 0) continue;
    std::cout << fmt::format("  {:>8}  {:>6}  {}\n", id.visits[q],
                             id.epsilon[q] < 1.0 ? fmt::format("{:.4f}", id.epsilon[q]) : "none",
                             printable(g.state_name(q)));
  }
  if (!id.unmodelled.empty()) {
    std::cout << fmt::format("\nunmodelled events ({}; counted into theta of their state):\n",
                             id.unmodelled.size());
    for (const auto& u : id.unmodelled)
      std::cout << fmt::format("  {:>8}  {} at {}{} (first on line {})\n", u.count,
                               printable(u.event), printable(g.state_name(u.state)),
                               u.in_alphabet ? "" : " [not a model event]", u.first_line);
  }
  if (!id.unvisited.empty()) {
    std::cout << fmt::format("\nunvisited states ({}; fallback '{}'):\n", id.unvisited.size(),
                             to_string(o.fallback));
    const std::size_t limit = 30;
    for (std::size_t i = 0; i < id.unvisited.size() && i < limit; ++i)
      std::cout << "  " << printable(g.state_name(id.unvisited[i])) << '\n';
    if (id.unvisited.size() > limit)
      std::cout << fmt::format("  ... and {} more (--json lists them all)\n",
                               id.unvisited.size() - limit);
  }
  if (id.unobserved)
    std::cout << fmt::format(
        "\n{} transitions of visited states were never observed (estimate 0)\n", id.unobserved);
}

// ---- identify ------------------------------------------------------------------------------

struct identify_args {
  std::filesystem::path model;
  std::filesystem::path traces;
  std::optional<std::filesystem::path> output;
  std::optional<std::filesystem::path> history;
  double theta = 0.01;
  double alpha = 0.05;
  bool restart = false;
  std::string fallback = "uniform";
  std::vector<std::string> track;
  common_options common;
};

void run_identify(const identify_args& a) {
  check_output(a.output, {a.model, a.traces}, a.common);
  check_output(a.history, {a.model, a.traces}, a.common);
  automaton plant = load_structure(a.model, &a.common);
  identify_options o;
  o.theta = a.theta;
  o.alpha = a.alpha;
  o.restart_each_line = a.restart;
  o.fallback = parse_unvisited_fallback(a.fallback);
  for (const auto& t : a.track) o.track.push_back(split_entry(t));
  const std::vector<mission_trace> traces = read_traces(a.traces);
  std::size_t events = 0;
  for (const mission_trace& m : traces) events += m.events.size();
  if (events == 0)
    throw model_error(fmt::format(
        "{}: no events ({} missions): nothing to identify the costs from, every state would get "
        "the fallback '{}'",
        a.traces.string(), traces.size(), a.fallback));
  identification id = identify(plant, traces, o);
  if (!id.unvisited.empty())
    warn(a.common, fmt::format("{} of {} states were never visited: their costs are the "
                               "fallback '{}' (--unvisited)",
                               id.unvisited.size(), plant.num_states(), a.fallback));
  if (a.output) write_file_atomically(*a.output, to_costs_csv(id.plant));
  if (a.history) write_file_atomically(*a.history, history_csv(id));
  for (const auto& u : id.unmodelled)
    if (!u.in_alphabet)
      warn(a.common,
           fmt::format("'{}' is not an event of the model ({}, first on line {}); "
                       "counted as unmodelled{}",
                       u.event,
                       u.count == 1 ? std::string("once") : fmt::format("{} times", u.count),
                       u.first_line, did_you_mean(u.event, plant.events().names())));
  const auto totals = total_costs(id.plant);
  const std::size_t full_rows =
      std::count_if(totals.begin(), totals.end(), [](double t) { return t >= 1.0; });
  if (full_rows)
    warn(a.common, fmt::format("{} states have total cost 1 (theta 0 and no exit observed): the "
                               "measure needs theta > 0",
                               full_rows));
  if (a.common.json) {
    nlohmann::json j = identification_to_json(id);
    j["fallback"] = a.fallback;
    j["fallback_states"] = id.unvisited.size();
    j["model"] = a.model.string();
    j["traces"] = a.traces.string();
    if (a.output) j["output"] = a.output->string();
    if (a.history) j["history"] = a.history->string();
    print_json(j);
    return;
  }
  print_identification(id, o);
  if (a.output) std::cout << fmt::format("\ncosts written to {}\n", a.output->string());
  if (a.history) std::cout << fmt::format("history written to {}\n", a.history->string());
}

}  // namespace

void register_identify(CLI::App& app) {
  auto a = std::make_shared<identify_args>();
  CLI::App* cmd = app.add_subcommand(
      "identify", "Estimate the event costs of a model from event traces (one mission per line)");
  cmd->add_option("model", a->model, "Model file (.yaml, .json, .gen)")->required();
  cmd->add_option("traces", a->traces, "Trace file: one mission per line, events by name")
      ->required();
  add_real_option(*cmd, "--theta", a->theta, "Residue kept at every state for unmodelled events",
                  {0.0, 1.0, false, true})
      ->capture_default_str();
  add_real_option(*cmd, "--alpha", a->alpha, "Confidence 1 - alpha of the Hoeffding accuracies",
                  {0.0, 1.0, true, true})
      ->capture_default_str();
  cmd->add_flag("--restart-each-line", a->restart,
                "Each line is a walk from the initial state; its end is an exit from the model");
  cmd->add_option("--unvisited", a->fallback, "Costs of unvisited states: uniform or zero")
      ->check(CLI::IsMember({"uniform", "zero"}))
      ->capture_default_str();
  cmd->add_option("--track", a->track,
                  "STATE:EVENT whose convergence goes to --history (default: six busy entries)");
  cmd->add_option("-o,--output", a->output, "Write the costs as CSV state,event,cost");
  cmd->add_option("--history", a->history, "Write the convergence of tracked entries as CSV");
  add_output_options(*cmd, a->common, false);
  add_common_options(*cmd, a->common);
  add_max_states_option(*cmd, a->common);
  cmd->callback([a] { run_identify(*a); });
}

}  // namespace musel::cli
