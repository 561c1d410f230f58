#pragma once
/// The physical test bed end to end (docs/testbed.md): robots in the Enki arena run missions
/// against the DES control module over TCP on loopback, every event and decision crossing the
/// wire as the JSON lines of docs/protocol.md. run_fleet runs a batch of missions with several
/// robots at once (one TCP session each); fleet_engine is the test bed as a mission_engine for
/// the experiment pipeline (robot/experiment/): open-plant missions for the identification,
/// and supervisors plugged into a running DCM one after the other for the evaluation.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "musel/dcm/client.hpp"
#include "musel/dcm/http_view.hpp"
#include "musel/dcm/session.hpp"
#include "musel/identify/identify.hpp"
#include "musel/identify/traces.hpp"
#include "musel/robot/enki/arena.hpp"
#include "musel/robot/enki/runner.hpp"
#include "musel/robot/sim/engine.hpp"
#include "musel/robot/sim/evaluate.hpp"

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
  /// Each robot's link: timeouts, token, TLS.
  tcp_link_options link;
  /// Send each robot's pose with its events (the live view's arena, testbed_live).
  bool report_pose = false;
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

/// The arena's static geometry as the live view's /api/arena serves it (docs/protocol.md):
/// {"name", "length_unit": "cm", "width", "height", "base": {x, y, radius}, "obstacles":
/// [{name, x, y, width, height, angle}], "units": [{name, kind, x, y, radius}], "enemy":
/// {x, y, radius, wander_radius} (its post: the enemy wanders around it)}.
std::string arena_geometry_json(const arena_scenario& world);

/// The live view of the test bed's DCMs (musel paper --live): each DCM the test bed starts
/// gets the view (http_view) on the same address while it runs, with the arena's geometry
/// and the robots' reported poses; the first DCM's view picks the port when it is 0, the
/// next ones bind that port again. Between two DCMs the address is closed for a moment (the
/// page reconnects by itself).
///
///     auto live = std::make_shared<testbed_live>(view_options, world);
///     fleet_engine_options fo;
///     fo.live = live;
class testbed_live {
 public:
  /// `options.arena` is replaced by the geometry of `world`. Throws std::runtime_error as
  /// http_view::check does (an address that is not loopback without auth).
  testbed_live(http_view_options options, const arena_scenario& world);
  /// Serves `d` (built with dcm_server_config::live) until the returned view is destroyed or
  /// stopped. Throws std::runtime_error when the first view cannot bind its address; a later
  /// one whose port was taken meanwhile binds a free port instead (on_attach names it).
  std::unique_ptr<http_view> attach(dcm& d);
  /// The view's port: the options' until a view has started, then the bound one.
  std::uint16_t port() const noexcept { return options_.port; }
  const std::string& host() const noexcept { return options_.host; }
  /// DCMs served so far.
  std::size_t attached() const noexcept { return attached_; }
  /// Called after every attach with the view's address (the URL to open is
  /// http://HOST:PORT/).
  std::function<void(const std::string& host, std::uint16_t port, std::size_t attached)> on_attach;

 private:
  http_view_options options_;
  std::size_t attached_ = 0;
};

using testbed_progress = stage_progress;

struct testbed_stage {
  std::string stage;
  fleet_run run;  ///< missions dropped after summarising, the figures kept
};

struct fleet_engine_options {
  /// Robots at once, each a thread with its own TCP session to a DCM on loopback.
  std::size_t robots = 2;
  /// Where the supervisors handed to the DCM are written (s1.yaml, s2.yaml, s-star.json,
  /// optimal.json: the contender's name in lower case, '*' as "-star", .yaml for an automaton
  /// and .json for state feedback), as a robot's DCM would load them; empty: a temporary
  /// folder, removed when the engine goes.
  std::filesystem::path supervisor_dir;
  /// The contender whose evaluation mission is drawn in the snapshot (none: no snapshot), and
  /// which mission: none, the returned mission with the most events (the first such; the
  /// first mission if none returned). It is run again with its trajectory recorded once its
  /// evaluation is over, and must repeat its evaluation run event for event.
  std::optional<std::string> snapshot_of = "optimal";
  std::optional<std::size_t> snapshot_mission;
  std::function<void(const testbed_progress&)> on_progress;
  /// The live view (musel paper --live): every DCM of the engine is built with
  /// dcm_server_config::live, served by it while it runs, and its robots report their poses.
  std::shared_ptr<testbed_live> live;
};

/// The test bed as a mission_engine: every mission is an Enki mission whose events and
/// decisions go over TCP to a DCM on an ephemeral loopback port, started for each batch.
class fleet_engine final : public mission_engine {
 public:
  /// `plant` is the model the DCM serves (without costs).
  fleet_engine(arena_scenario world, automaton plant, fleet_engine_options options = {});
  ~fleet_engine() override;
  fleet_engine(const fleet_engine&) = delete;
  fleet_engine& operator=(const fleet_engine&) = delete;

  std::string name() const override { return "enki"; }
  const automaton& plant() const override { return plant_; }
  /// The open plant's missions, decisions drawn uniformly by the DCM.
  identification identify(std::size_t missions, std::uint64_t seed,
                          const identify_options& options) override;
  /// One DCM with the costs of `costed_plant` (decisions sampled from the closed loop's
  /// costs); each supervisor is written to a file and plugged in over the protocol (a "load"
  /// request), and the robots' next resets take it. Throws model_error when the DCM does not
  /// load a file.
  evaluation evaluate(const std::vector<engine_contender>& contenders,
                      const automaton& costed_plant, const evaluation_options& options) override;

  const arena_scenario& world() const noexcept { return world_; }
  /// The identification's missions as traces (docs/identify.md).
  const std::vector<mission_trace>& identify_traces() const noexcept { return identify_traces_; }
  /// One stage per fleet run (identification, then one per contender), in order.
  const std::vector<testbed_stage>& stages() const noexcept { return stages_; }
  /// The snapshot mission, with its trajectory (empty before the evaluation).
  const arena_mission& snapshot() const noexcept { return snapshot_; }
  /// The supervisor files loaded into the DCM, in order.
  const std::vector<std::string>& supervisor_files() const noexcept { return supervisor_files_; }

 private:
  class folder;
  // One batch of missions, its progress reported as `stage` (its start too when `announce`).
  fleet_run stage(const std::string& stage, std::uint16_t port, std::size_t missions,
                  std::uint64_t seed, bool announce);
  arena_scenario world_;
  automaton plant_;
  fleet_engine_options o_;
  std::unique_ptr<folder> folder_;
  std::vector<mission_trace> identify_traces_;
  std::vector<testbed_stage> stages_;
  arena_mission snapshot_;
  std::vector<std::string> supervisor_files_;
};

}  // namespace musel
