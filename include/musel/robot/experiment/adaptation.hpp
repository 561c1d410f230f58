#pragma once
/// The on-line adaptation experiment (docs/adaptation.md, "The experiment"): a scenario whose
/// world changes after a mission, and four contenders over the same missions (common random
/// numbers): the supervisor synthesised before the change and kept (fixed), the adaptive DCM
/// that starts from it and redesigns when it sees the costs drift (adaptive), the supervisor
/// that switches to the optimum for the changed world at the change (oracle), and the open
/// plant (null). A stationary run of the same scenario without its change counts the adaptive
/// DCM's false redesigns against the α budget its tests spent.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "musel/dcm/adaptation.hpp"
#include "musel/identify/identify.hpp"
#include "musel/robot/enki/arena.hpp"
#include "musel/robot/scenario/scenario.hpp"
#include "musel/robot/sim/engine.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel {

/// The adaptive DCM's settings for the robot model (docs/adaptation.md, "The experiment" says
/// why): a window of 400 visits, ε = 0.05, δ = 0.05, a state tested once its window is full
/// (400 visits), 10 tests per window, θ = 0.01 (the identification's), synchronous redesigns.
adaptation_options robot_adaptation_defaults();

struct adaptation_experiment_options {
  /// Open-plant missions the costs in force before the change are identified from (in the
  /// world before the change), and their seed.
  std::size_t identify_missions = 1200;
  std::uint64_t identify_seed = 2005;
  /// The oracle's costs: identify_missions open-plant missions of the changed world, from this
  /// seed (separate from the evaluation's).
  std::uint64_t oracle_identify_seed = 2006;
  /// Missions of the run, 0 .. missions − 1, every contender over the same ones from `seed`;
  /// 0: the change's mission + 2400.
  std::size_t missions = 0;
  std::uint64_t seed = 2004;
  identify_options identify;
  /// The adaptive DCM (synchronous is forced on, the state folder off: the experiment must
  /// reproduce); redesigns use its synthesis rule, as do the fixed and the oracle supervisors.
  adaptation_options adapt = robot_adaptation_defaults();
  convention conv = convention::redistribute;
  /// The stationary run: this many missions of the scenario without its change under the
  /// adaptive DCM, from stationary_seed; 0 leaves it out.
  std::size_t stationary_missions = 5000;
  std::uint64_t stationary_seed = 2007;
  /// Worker threads for the independent contenders; results do not depend on it.
  std::size_t threads = 2;
  std::function<void(const stage_progress&)> on_progress;
};

/// One contender's missions.
struct adaptation_contender {
  std::string key;                  ///< "fixed", "adaptive", "oracle", "null" (the JSON keys)
  std::string name;                 ///< for tables and figures
  std::vector<double> performance;  ///< per mission (Σ χ over the states entered)
  std::vector<double> cumulative;   ///< after each mission
  /// Σ performance over the missions from the change on (change_at .. missions − 1).
  double cumulative_after_change = 0.0;
  std::size_t robots_lost = 0;  ///< over the whole run
  std::size_t robots_lost_after_change = 0;
};

/// A redesign of the adaptive DCM. It is triggered when the mission before `mission` ends
/// (synchronous: before that mission's reset is answered), so mission `mission` is the first
/// that runs under the new supervisor: the swap.
struct adaptation_swap {
  std::size_t mission = 0;
  redesign_record record;
};

struct adaptation_experiment_result {
  std::size_t change_at = 0;  ///< the first mission of the changed world
  std::size_t missions = 0;
  std::uint64_t seed = 0;
  std::vector<std::pair<std::string, double>> change;  ///< the scenario's change.scale
  adaptation_options adapt;                            ///< log and hooks empty
  /// The costs before the change (identified in the world as written) and after it (the
  /// oracle's), with the supervisors synthesised from them.
  identification before, after;
  synthesis_result fixed_rule, oracle_rule;
  /// μ(initial) of the fixed and the oracle supervisors under the costs after the change.
  double fixed_mu_after = 0.0, oracle_mu_after = 0.0;
  /// Decision states where the two supervisors enable different commands.
  std::size_t differing_states = 0;
  std::vector<adaptation_contender> contenders;  ///< fixed, adaptive, oracle, null
  /// The adaptive DCM's successful redesigns over the run (failed ones are in failed_swaps).
  std::vector<adaptation_swap> swaps;
  std::vector<adaptation_swap> failed_swaps;
  /// The first swap at or after change_at, minus change_at: the missions the changed world ran
  /// under the old supervisor. None when the DCM never swapped after the change.
  std::optional<std::size_t> detection_delay;
  /// Swaps before the change: false redesigns of the drift run.
  std::size_t redesigns_before_change = 0;
  double alpha_spent = 0.0;  ///< by the drift run's tests
  std::uint64_t tests = 0;
  /// The stationary run: its missions, its redesigns, the α its tests spent (the bound on the
  /// expected false redesigns) and how many tests. Its redesigns are of two kinds
  /// (docs/adaptation.md, "Two tests"): by the drift test, against what the supervisor in force
  /// showed (false: the world did not change), and by the design check, the model's costs found
  /// wrong under the supervisor (at most once per state: its costs are learned then).
  std::size_t stationary_missions = 0;
  std::uint64_t stationary_seed = 0;
  std::vector<std::size_t> false_redesigns;           ///< missions, by the drift test
  std::vector<std::size_t> design_corrections;        ///< missions, by the design check only
  std::vector<redesign_record> stationary_redesigns;  ///< all of them, with what moved
  double stationary_alpha_spent = 0.0;
  std::uint64_t stationary_tests = 0;
  double seconds = 0.0;

  const adaptation_contender& contender(const std::string& key) const;
};

/// Runs the experiment on `world` (which must have a change) with `plant` (without costs is
/// fine). Throws model_error for a scenario without change, a change at or after the last
/// mission, or options that do not fit.
///
///     adaptation_experiment_result r = run_adaptation_experiment(
///         read_scenario("examples/robot/scenario-drift.yaml"), plant, {});
adaptation_experiment_result run_adaptation_experiment(
    const scenario& world, const automaton& plant, const adaptation_experiment_options& options);

/// The same experiment on physics (docs/adaptation.md, "On physics"): Enki robots in `world`
/// (an arena with a change) against DCM servers on loopback TCP, every event and decision
/// over the wire. The identification before the change is `before` when given (the test bed's
/// own identification of the arena as written), else identify_missions open-plant missions
/// from identify_seed. The adaptive DCM and the stationary run have one robot, so that the
/// missions reach the DCM in order and the swaps reproduce; the other contenders have
/// `robots` robots at once (their missions do not depend on it). Missions 0: the change's
/// mission + 900. Throws as run_adaptation_experiment, and dcm_unavailable when a loopback
/// session fails.
adaptation_experiment_result run_adaptation_testbed(
    const arena_scenario& world, const automaton& plant,
    const adaptation_experiment_options& options, const std::optional<identification>& before = {},
    std::size_t robots = 2);

/// `mission,<name>...`: every contender's cumulative performance after each mission (1-based).
std::string adaptation_csv(const adaptation_experiment_result& r);

}  // namespace musel
