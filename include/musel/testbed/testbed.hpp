#pragma once
/// The physical test bed end to end (docs/testbed.md): robots in the Enki arena run missions
/// against the DES control module over TCP on loopback, every event and decision crossing the
/// wire as the JSON lines of docs/protocol.md. run_fleet runs a batch of missions with several
/// robots at once (one TCP session each); run_testbed does the paper's experiment on physics:
/// Π̃ identified from open-plant missions, S* and the optimum synthesised, and G, S1, S2, S*
/// and the optimum evaluated over the same missions, supervisors plugged into the running DCM
/// one after the other.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "musel/dcm/session.hpp"
#include "musel/enki/arena.hpp"
#include "musel/enki/runner.hpp"
#include "musel/identify/identify.hpp"
#include "musel/identify/traces.hpp"
#include "musel/sim/evaluate.hpp"
#include "musel/synth/synthesize.hpp"

namespace musel {

/// A batch of arena missions against a DCM at host:port.
struct fleet_options {
  std::string host = "127.0.0.1";
  std::uint16_t port = 0;
  std::size_t missions = 400;
  /// Mission i (first_mission ≤ i < first_mission + missions) draws its world from (seed, i):
  /// the same missions whatever the supervisor (common random numbers).
  std::uint64_t seed = 1;
  std::size_t first_mission = 0;
  /// Robots at once, each a thread with its own TCP session; missions go to whichever robot
  /// is free. The missions do not depend on it.
  std::size_t robots = 2;
  /// Record the trajectory of this mission (for a snapshot).
  std::optional<std::size_t> trajectory_of;
  /// After every finished mission (calls are serialised).
  std::function<void(std::size_t done, std::size_t total)> on_progress;
};

struct fleet_run {
  std::vector<arena_mission> missions;  ///< by mission index
  double seconds = 0.0;                 ///< wall clock
  double simulated_seconds = 0.0;       ///< Σ mission durations
  std::uint64_t control_steps = 0;
  std::uint64_t requests = 0;  ///< round trips with the DCM (resets, events, decisions)
  std::uint64_t dcm_errors = 0;
};

/// Runs the missions. Throws dcm_unavailable when a robot cannot connect, or when the DCM goes
/// away during the batch (the missions finished so far are in the message, not returned).
///
///     fleet_run r = run_fleet(read_arena_scenario("arena.yaml"), {.port = srv.port()});
fleet_run run_fleet(const arena_scenario& world, const fleet_options& options);

/// The missions as trace lines (docs/identify.md) and as named missions for summarize_missions.
std::vector<mission_trace> fleet_traces(const fleet_run& r);
std::vector<named_mission> fleet_named_missions(const fleet_run& r);

/// The robot process (`musel robot`): missions one after the other over one session with a
/// DCM, and what to do when the DCM goes away.
struct robot_options {
  std::size_t missions = 1;
  std::size_t first_mission = 0;
  std::uint64_t seed = 1;
  bool real_time = false;
  /// Record the trajectory of this mission (for a snapshot).
  std::optional<std::size_t> trajectory_of;
  /// After the DCM is lost, this many attempts to connect again, attempt k after k ×
  /// reconnect_delay; on success the next mission runs on the new session (the interrupted
  /// one is not run again). 0: stop at the first loss.
  std::size_t reconnect = 0;
  std::chrono::milliseconds reconnect_delay{200};
  std::function<void(const arena_event&)> on_event;
  /// After every mission, an interrupted one included (write its trace line here).
  std::function<void(const arena_mission&)> on_mission;
  /// One line for people: a lost DCM, a reconnect attempt and its outcome.
  std::function<void(const std::string&)> on_notice;
};

struct robot_run {
  std::vector<arena_mission> missions;  ///< in the order they ran, interrupted ones included
  std::size_t dcm_losses = 0;
  std::size_t reconnects = 0;
  /// The DCM was lost and could not be reached again: the run stopped early.
  bool dcm_gone = false;
};

/// Runs the robot. `connect` opens a session (a tcp_link, say) and throws dcm_unavailable when
/// it cannot; the first connection's failure propagates, later ones count as failed attempts.
///
///     robot_run r = run_robot(runner, [&] { return std::make_unique<tcp_link>(host, port); },
///                             {.missions = 20, .seed = 7});
robot_run run_robot(const arena_runner& runner,
                    const std::function<std::unique_ptr<dcm_link>()>& connect,
                    const robot_options& options);

/// A stage of run_testbed starting (total 0) or `done` of `total` missions into it.
struct testbed_progress {
  std::string stage;
  std::size_t done = 0;
  std::size_t total = 0;
};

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
};

struct testbed_stage {
  std::string stage;
  fleet_run run;  ///< missions dropped after summarising, the figures kept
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
  double seconds = 0.0;
};

/// The experiment on physics. `plant` is the model the DCM serves (without costs), `s1` and
/// `s2` the supcon supervisors of the paper's specifications. Starts a DCM server on an
/// ephemeral loopback port and stops it before returning. Throws model_error or parse_error
/// for inputs that do not fit, dcm_unavailable when the loopback session fails.
testbed_result run_testbed(const arena_scenario& world, const automaton& plant, const automaton& s1,
                           const automaton& s2, const testbed_options& options = {});

}  // namespace musel
