#pragma once
/// The paper's experiment end to end (docs/paper.md): the robot of Section V identified from
/// simulated missions, Table II (μᵏ by iteration, the paper's rule and the exact optimum),
/// Table III and Figure 5 (400 missions under G, S1, S2, S*, the optimum and Q-learning's
/// greedy policy), the Q-learning baseline and its learning curve, and a measured Table IV —
/// with a report in Markdown, CSVs and gnuplot figures.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "musel/dcm/http_view.hpp"
#include "musel/identify/identify.hpp"
#include "musel/learn/qlearning.hpp"
#include "musel/robot/experiment/adaptation.hpp"
#include "musel/robot/experiment/experiment.hpp"
#include "musel/robot/sim/evaluate.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel {

using paper_progress = stage_progress;

/// The Q-learning settings of the paper run: qlearning_options' defaults with 20000 missions
/// and a checkpoint every 100.
qlearning_options paper_learning_defaults();

/// Where the missions of the experiment run: the mission simulator only, or also the
/// physical test bed (Enki robots against the DCM over TCP, docs/testbed.md).
enum class paper_engine { simulator, enki };
/// "simulator" or "enki"; parse_paper_engine throws model_error on other names.
std::string to_string(paper_engine e);
paper_engine parse_paper_engine(const std::string& name);

struct paper_options {
  /// The scenario folder: plant.yaml, scenario.yaml, spec-s1.yaml and spec-s2.yaml.
  std::filesystem::path robot_dir = "examples/robot";
  /// Where report.md, the CSVs, gnuplot scripts and figures go (created if needed); empty:
  /// nothing is written.
  std::filesystem::path out;
  /// The seed of the evaluation missions; the identification uses seed + 1 and Q-learning
  /// seed + 2.
  std::uint64_t seed = 2004;
  std::size_t identify_missions = 1200;
  std::size_t evaluate_missions = 400;
  /// The residue of the identification (identify_options::theta).
  double theta = 0.01;
  /// Q-learning settings; its seed is replaced by seed + 2.
  qlearning_options learning = paper_learning_defaults();
  /// Draw the figures with gnuplot (when found on PATH; otherwise a warning and the CSVs).
  bool figures = true;
  std::string gnuplot = "gnuplot";
  /// Worker threads for the independent stages (1: everything in the calling thread). The
  /// results do not depend on it.
  std::size_t threads = 2;
  /// Progress; calls are serialised (they may come from worker threads).
  std::function<void(const paper_progress&)> on_progress;
  /// enki: the experiment is repeated on physics (identification, synthesis, Table III and
  /// Figure 5 from Enki missions through the DCM over TCP) and reported beside the simulator's.
  paper_engine engine = paper_engine::simulator;
  /// The arena scenario of the test bed (empty: robot_dir / "arena.yaml").
  std::filesystem::path arena;
  /// The mission of the optimum's evaluation drawn in the arena picture (none: the returned
  /// mission with the most events).
  std::optional<std::size_t> snapshot_mission;
  /// The adaptation experiment (docs/adaptation.md, "The experiment") on the drift scenario
  /// (empty: robot_dir / "scenario-drift.yaml"): fixed S*, the adaptive DCM, the oracle and
  /// the open plant over the same missions of a world that changes, and a stationary run of
  /// adaptation_stationary_missions for the false redesigns. Seeds: evaluation seed,
  /// identification seed + 1 (before the change) and seed + 3 (after), stationary seed + 4.
  bool adaptation = true;
  std::filesystem::path drift_scenario;
  std::size_t adaptation_stationary_missions = 5000;
  /// With paper_engine::enki and adaptation: the experiment again on physics, on this arena
  /// with a change (empty: robot_dir / "arena-drift.yaml"), the costs before the change those
  /// the test bed identified, the oracle's from enki_adaptation_identify_missions missions of
  /// the changed arena; enki_adaptation_missions missions (0: the change's mission + 900) and
  /// a stationary run of enki_adaptation_stationary_missions.
  std::filesystem::path arena_drift;
  std::size_t enki_adaptation_missions = 0;
  std::size_t enki_adaptation_identify_missions = 600;
  std::size_t enki_adaptation_stationary_missions = 1000;
  /// With paper_engine::enki: the live view (musel paper --live HOST:PORT) of the test bed's
  /// DCMs, one after the other (the identification's, then the evaluation's), with the arena
  /// and the robots' poses; `arena` is filled in from the test bed's arena. on_live is called
  /// each time a DCM's view starts. The adaptation experiment on physics is not shown.
  std::optional<http_view_options> live;
  std::function<void(const std::string& host, std::uint16_t port, std::size_t attached)> on_live;
};

/// One contender of Table III.
struct paper_supervisor {
  std::string key;   ///< "null", "S1", "S2", "S*", "optimal", "Q-learning" (the JSON keys)
  std::string name;  ///< its column in the tables ("G" for the null supervisor)
  /// Size: the supervisor automaton's states for S1 and S2 (supcon), the accessible states of
  /// the closed loop for state feedback (the plant's for G).
  std::size_t states = 0;
  std::size_t transitions = 0;
  double mu_initial = 0.0;
  mission_statistics stats;
};

/// One row of the measured Table IV.
struct paper_table4_row {
  std::string item;
  std::string q_learning;
  std::string mu_selection;
  bool timing = false;  ///< wall-clock content (not reproducible)
};

struct paper_stage_time {
  std::string stage;
  double seconds = 0.0;
};

/// The experiment on physics (paper_engine::enki).
struct paper_enki_result {
  std::filesystem::path arena;
  std::size_t robots = 0;  ///< robots at once (paper_options::threads)
  testbed_result bed;
  /// G, S1, S2, S*, optimal, with their Table III rows from the Enki missions and μ from the
  /// costs identified on physics.
  std::vector<paper_supervisor> supervisors;
  double mu_star = 0.0;
  bool optimum_is_best = false;  ///< μ of the optimum ≥ every other contender's (1e-9)
  std::vector<std::string> conclusions;
  /// The adaptation experiment on physics, and the arena it ran on.
  std::optional<adaptation_experiment_result> adaptation;
  std::filesystem::path arena_drift;
};

struct paper_result {
  std::uint64_t seed = 0, identify_seed = 0, learning_seed = 0;
  std::filesystem::path robot_dir;
  std::size_t plant_states = 0, plant_transitions = 0, plant_events = 0;
  std::size_t controllable_events = 0;
  identification id;
  synthesis_result paper_rule, optimal_rule;
  double mu_star = 0.0;  ///< μ at the initial state of the optimum
  /// The same over Q-learning's action space (one controllable event per decision:
  /// synthesize with single = true).
  double mu_star_single = 0.0;
  std::vector<paper_supervisor> supervisors;  ///< G, S1, S2, S*, optimal, Q-learning
  evaluation ev;                              ///< Table III, same order
  qlearning_result learning;
  qlearning_options learning_options;
  std::vector<paper_table4_row> table4;
  /// Plain-language checks of the paper's conclusions on this run (docs/paper.md).
  std::vector<std::string> conclusions;
  bool optimum_is_best = false;       ///< μ of the optimum ≥ every other contender's (1e-9)
  std::vector<std::string> files;     ///< written, relative to options.out
  std::vector<std::string> warnings;  ///< for example gnuplot missing
  std::vector<paper_stage_time> times;
  double seconds = 0.0;
  std::string report;                     ///< report.md
  std::optional<paper_enki_result> enki;  ///< with paper_engine::enki
  /// With paper_options::adaptation, and the scenario file it ran on.
  std::optional<adaptation_experiment_result> adaptation;
  std::filesystem::path drift_scenario;
};

/// Runs everything. Throws parse_error or model_error for unreadable or invalid inputs (an
/// empty supcon supervisor, say) and std::runtime_error when an output cannot be written.
///
///     paper_result r = run_paper({.out = "out/paper"});
///     std::cout << paper_tables_text(r);
paper_result run_paper(const paper_options& options = {});

/// The tables as text (what `musel paper` prints): plant, identification, Table II, Table
/// III, the Q-learning summary and Table IV. Timings appear only in lines with "wall time".
std::string paper_tables_text(const paper_result& r);

/// The results as one JSON object (`musel paper --json`, docs/paper.md): seeds, plant,
/// identification, Table II, every contender's statistics, Q-learning, Table IV, the test bed
/// with paper_engine::enki, conclusions, times. `out` is the folder named in "out".
nlohmann::json paper_to_json(const paper_result& r, const std::filesystem::path& out = {});

/// The CSVs run_paper writes.
std::string table2_csv(const paper_result& r);  ///< k,paper,optimal
std::string table3_csv(const paper_result& r);  ///< item,<contender>...
std::string table3_csv(const std::vector<paper_supervisor>& supervisors);
std::string table4_csv(const paper_result& r);  ///< item,q_learning,mu_selection

}  // namespace musel
