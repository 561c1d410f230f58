#pragma once
/// The experiment pipeline, written once for every front-end (`musel evaluate`, `musel paper`,
/// the test bed): event costs given or identified from open-plant missions, the supcon
/// supervisors of specifications (an empty one is an error), the given supervisors, the
/// synthesised ones (the paper's rule and the exact optimum), and all of them evaluated over
/// the same missions. Where the missions run is a parameter: a mission_engine, the simulator
/// (simulator_engine) or Enki robots against the DCM over TCP (fleet_engine).
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "musel/identify/identify.hpp"
#include "musel/robot/sim/engine.hpp"
#include "musel/robot/testbed/testbed.hpp"
#include "musel/supcon/supcon.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel {

using experiment_progress = stage_progress;

struct experiment_options {
  /// The plant with its event costs; none: the costs are identified from identify_missions
  /// open-plant missions of the engine, from identify_seed.
  std::optional<automaton> costed_plant;
  std::size_t identify_missions = 1200;
  std::uint64_t identify_seed = 2005;
  identify_options identify;
  /// The contenders, in this order: the open plant (named null_name; none: left out), the
  /// supcon supervisor of each specification, the given supervisors, then S* (the paper's
  /// rule, named paper_name) and the exact optimum (optimal_name); a name set to none leaves
  /// that contender out.
  std::optional<std::string> null_name = "G";
  std::vector<std::pair<std::string, automaton>> specs;
  std::vector<std::pair<std::string, supervisor>> supervisors;
  std::optional<std::string> paper_name = "S*";
  std::optional<std::string> optimal_name = "optimal";
  /// The cost convention of the closed loops: synthesis, μ and the evaluation.
  convention conv = convention::redistribute;
  std::size_t evaluate_missions = 400;
  std::uint64_t seed = 2004;
  /// Threads for independent stages (the identification beside supcon). Results do not
  /// depend on it.
  std::size_t threads = 2;
  std::function<void(const experiment_progress&)> on_progress;
};

/// One contender as the pipeline made it.
struct experiment_contender {
  /// "null" for the open plant, else the name (the JSON key of `musel paper`).
  std::string key;
  engine_contender contender;
  /// Size: a supervisor automaton's states and transitions, the accessible part of the closed
  /// loop for state feedback, the plant's accessible part for the open plant.
  std::size_t states = 0;
  std::size_t transitions = 0;
};

/// Everything before the missions of the evaluation.
struct experiment_plan {
  std::optional<identification> id;   ///< when the costs were identified
  automaton costed;                   ///< the plant with the costs in force
  std::vector<supcon_result> supcon;  ///< one per specification, in order
  std::optional<synthesis_result> paper_rule, optimal_rule;
  std::vector<experiment_contender> contenders;
  double identify_seconds = 0.0, supcon_seconds = 0.0, synthesis_seconds = 0.0;
};

/// The size of a contender (experiment_contender::states and transitions).
std::pair<std::size_t, std::size_t> contender_size(const automaton& costed_plant,
                                                   const std::optional<supervisor>& s,
                                                   convention c);

/// Costs, supcon, synthesis and the contenders. Throws model_error for an empty supcon
/// supervisor (naming the specification), invalid costs or options.
experiment_plan plan_experiment(mission_engine& engine, const experiment_options& options);

/// The plan's contenders over options.evaluate_missions missions from options.seed.
evaluation evaluate_plan(mission_engine& engine, const experiment_plan& plan,
                         const experiment_options& options);

struct experiment_result {
  experiment_plan plan;
  evaluation ev;  ///< rows in the order of plan.contenders
};

/// plan_experiment, then evaluate_plan.
///
///     simulator sim(read_scenario("scenario.yaml"), plant);
///     simulator_engine engine(sim);
///     experiment_result r = run_experiment(engine, {.specs = {{"S1", spec}}});
experiment_result run_experiment(mission_engine& engine, const experiment_options& options);

/// The paper's experiment on physics (docs/testbed.md): run_experiment on a fleet_engine with
/// the contenders G, S1, S2, S* and the optimum.
struct testbed_options {
  std::size_t identify_missions = 1200;
  std::size_t evaluate_missions = 400;
  /// Seed of the evaluation missions; the identification uses seed + 1.
  std::uint64_t seed = 2004;
  double theta = 0.01;
  std::size_t robots = 2;
  /// Where the supervisors handed to the DCM are written (s1.yaml, s2.yaml, s-star.json,
  /// optimal.json, as a robot would load them); empty: a temporary folder, removed after.
  std::filesystem::path supervisor_dir;
  /// The evaluation mission drawn in the snapshot, under the optimum; none: the returned
  /// mission with the most events (the first such; the first mission if none returned).
  /// It is run again with its trajectory recorded once the evaluation is over, and must
  /// repeat its evaluation run event for event.
  std::optional<std::size_t> snapshot_mission;
  std::function<void(const testbed_progress&)> on_progress;
  /// The live view of its DCMs (fleet_engine_options::live).
  std::shared_ptr<testbed_live> live;
};

struct testbed_result {
  std::uint64_t seed = 0, identify_seed = 0;
  /// Identified from the open plant's Enki missions (decisions drawn uniformly by the DCM).
  identification id;
  std::vector<mission_trace> identify_traces;
  synthesis_result paper_rule, optimal_rule;
  /// Table III on physics: G, S1, S2, S*, optimal over the same missions; runs are empty.
  evaluation ev;
  /// One stage per fleet run (identification, then one per contender), in order.
  std::vector<testbed_stage> stages;
  arena_mission snapshot;  ///< the snapshot mission under the optimum, with its trajectory
  std::vector<std::string> supervisor_files;  ///< what was loaded into the DCM, in order
  /// The contenders as the pipeline made them (sizes included), in the order of ev.rows.
  std::vector<experiment_contender> contenders;
  double seconds = 0.0;
};

/// The experiment on physics. `plant` is the model the DCM serves (without costs), `s1` and
/// `s2` the supcon supervisors of the paper's specifications. Starts a DCM server on an
/// ephemeral loopback port for each batch and stops it before returning. Throws model_error or
/// parse_error for inputs that do not fit, dcm_unavailable when the loopback session fails.
testbed_result run_testbed(const arena_scenario& world, const automaton& plant, const automaton& s1,
                           const automaton& s2, const testbed_options& options = {});

}  // namespace musel
