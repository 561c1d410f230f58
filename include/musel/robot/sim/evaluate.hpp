#pragma once
/// Evaluation of supervisors on the simulated missions: every contender runs the same missions
/// (common random numbers), each run summarised as a row of the paper's Table III, with the
/// per-mission performance series of its Figure 5.
#include <cstdint>
#include <functional>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "musel/identify/identify.hpp"
#include "musel/robot/sim/simulator.hpp"
#include "musel/robot/stats/stats.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

/// The Table III row of a run (counting events by the simulator's event names).
mission_statistics summarize(const simulator& sim, const run_result& r);

/// A mission known only by what the robot reported: its events by name and how it ended (a
/// mission of the Enki arena, say, or a line of a trace file with its outcome).
struct named_mission {
  std::vector<std::string> events;
  mission_outcome outcome = mission_outcome::returned;
  double duration = 0.0;
  std::size_t waits = 0;  ///< decisions where the supervisor enabled nothing
};

/// The Table III row of missions given by event names, replayed through `plant` (without
/// costs is fine): each mission from the initial state, as the DES control module resets at
/// every mission start. An event the plant does not allow at the replayed state (or does not
/// know) is unmodelled and leaves the state unchanged; performance is Σ χ over the states
/// entered by modelled events, as summarize() counts it. `names` are the scenario's event
/// names (Table I). Throws model_error for a plant without initial state.
mission_statistics summarize_missions(const automaton& plant, const scenario_events& names,
                                      const std::vector<named_mission>& missions, std::string name);

/// A supervisor to evaluate: a name, how to make a fresh policy, and μ at the initial state.
struct contender {
  std::string name;
  std::function<std::unique_ptr<decision_policy>()> make;
  std::optional<double> mu_initial;
};

/// The null supervisor: uniform_policy, with μ at the initial state of `costed_plant` when it
/// has costs (the simulator's plant with identified costs, for example identify().plant).
contender null_contender(const automaton& costed_plant, std::string name = "G");
/// Supervisor `s` (state feedback or automaton) in the loop of `sim`; μ at the initial state
/// of apply(costed_plant, s, c) when `costed_plant` has costs. The contender refers to `sim`,
/// which must outlive it.
contender supervisor_contender(const simulator& sim, const automaton& costed_plant,
                               const supervisor& s, std::string name,
                               convention c = convention::redistribute);

struct evaluation_options {
  std::size_t missions = 400;
  std::uint64_t seed = 2004;
};

struct evaluation {
  std::size_t missions = 0;
  std::uint64_t seed = 0;
  std::vector<mission_statistics> rows;  ///< in the order of the contenders
  std::vector<run_result> runs;          ///< the runs behind the rows
  double seconds = 0.0;
};

/// Runs every contender over the same missions (same seed, same mission indices: common random
/// numbers) and summarises each.
///
///     evaluation ev = evaluate_supervisors(sim, {null_contender(sim), ...}, {.missions = 400});
evaluation evaluate_supervisors(const simulator& sim, const std::vector<contender>& contenders,
                                const evaluation_options& options = {});

/// Identification by simulation, as the paper does it: `missions` missions of the open plant
/// (uniform_policy) with seed `seed`, their traces replayed through the simulator's plant by
/// identify(). The result's plant carries the identified costs.
///
///     identification id = identify_by_simulation(sim, 1200, 7);
///     synthesis_result r = synthesize(id.plant);
identification identify_by_simulation(const simulator& sim, std::size_t missions,
                                      std::uint64_t seed, const identify_options& options = {});

/// A run's unmodelled events: [{"state", "event", "count"}], largest count first.
nlohmann::json unmodelled_to_json(const simulator& sim, const run_result& r);
/// The same for people (nothing when there are none).
std::string unmodelled_text(const simulator& sim, const run_result& r);

/// Table III as text: one column per contender (the lines of table3_lines()).
std::string table_text(const evaluation& ev);
/// Figure 5 as CSV: `mission,<name>,<name>...`, the cumulative performance after each mission.
std::string cumulative_csv(const evaluation& ev);

}  // namespace musel
