#pragma once
/// Missions of the physical test bed: the continuous control module (CVCM) of the robot in
/// an Enki arena, in the loop with the DES control module (DCM) through a dcm_link
/// (docs/arena-format.md, "Missions"). At 10 Hz control steps the robot runs the behaviour
/// of its current command, turns what happens into the events of Table I (C/D: detections,
/// battery thresholds, gripper faults, outcomes of supplies and fights, the return), reports
/// every event to the DCM and starts the command the DCM decides (D/C). The event grammar is
/// that of examples/robot/plant.yaml and of the abstract simulator (src/sim/simulator.cpp).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "musel/dcm/link.hpp"
#include "musel/policy/policy.hpp"
#include "musel/robot/enki/arena.hpp"
#include "musel/robot/enki/world.hpp"

namespace musel {

/// The random stream of mission i whose seed the runner gives the DCM at reset:
/// dcm.reset(stream_seed(seed, i, arena_decision_stream)). The same stream number as the
/// abstract simulator's decisions; the world's own streams are 1-5 and 7.
inline constexpr std::uint64_t arena_decision_stream = 6;

/// One mission, from start_mission to a return, a loss, a timeout or the loss of the DCM.
struct arena_mission {
  std::size_t index = 0;
  /// returned, destroyed (lose_fight), stranded (battery_dead), or timeout: cut off after
  /// max_mission_time, or when the DCM was lost (then dcm_lost is true).
  mission_outcome outcome = mission_outcome::timeout;
  bool dcm_lost = false;
  std::string dcm_message;  ///< what the link said when it was lost
  double duration = 0.0;    ///< s of mission time
  double final_battery = 1.0;
  double distance = 0.0;  ///< cm driven
  /// Every event the DCM acknowledged or refused, in order (start_mission first), by the
  /// scenario's event names; an event whose report found the DCM gone is not included.
  std::vector<std::string> events;
  std::vector<double> event_times;  ///< parallel to events (s)
  std::vector<pose> event_poses;    ///< the robot's pose at each event
  /// Reports the DCM answered with an error (for example impossible_event: the model did not
  /// foresee the event there). The robot goes on; the events stay in `events`.
  std::size_t dcm_errors = 0;
  std::size_t decisions = 0;  ///< decision points (reports with an offer, and asks again)
  std::size_t waits = 0;      ///< decision points where the DCM enabled none of the offer
  std::size_t control_steps = 0;
  /// The robot's and the enemy's pose after every control step (when asked for), the start
  /// pose first.
  std::vector<pose> trajectory;
  std::vector<pose> enemy_trajectory;
};

/// What a callback sees after every control step.
struct arena_frame {
  std::size_t mission = 0;
  double time = 0.0;
  pose robot;
  pose enemy;
  double battery = 1.0;
  arena_behaviour behaviour = arena_behaviour::wait;
};

/// What a callback sees for every event, after the DCM answered.
struct arena_event {
  std::size_t mission = 0;
  double time = 0.0;
  pose robot;
  std::string_view name;
  const dcm_reply* reply = nullptr;  ///< the DCM's answer
};

struct arena_run_options {
  bool record_trajectory = false;
  /// Sleep so that a control step takes 1/control_rate s of wall-clock time.
  bool real_time = false;
  /// Send the robot's pose with every event and decide (dcm_link::pose; the live view's
  /// arena, musel paper --live).
  bool report_pose = false;
  std::function<void(const arena_frame&)> on_step;
  std::function<void(const arena_event&)> on_event;
};

/// Runs missions of one arena scenario. Immutable after construction: one runner may serve
/// missions on several threads at once, each with its own dcm_link.
///
///     arena_runner runner(read_arena_scenario("examples/robot/arena.yaml"));
///     session_link link(dcm);
///     arena_mission m = runner.run_mission(link, 0, 2004, {});
class arena_runner {
 public:
  /// Throws model_error for an invalid scenario.
  explicit arena_runner(arena_scenario s);

  const arena_scenario& scenario() const noexcept { return scenario_; }
  /// The arena mission `index` runs in: scenario() before its change (or without one),
  /// changed(scenario()) from change->after_mission on.
  const arena_scenario& scenario_at(std::size_t index) const noexcept {
    return at_mission(scenario_, after_, index);
  }

  /// Mission `index`: dcm.reset(stream_seed(seed, index, arena_decision_stream)), the report
  /// start_mission, then control steps until the mission ends. The world's randomness comes
  /// from streams seeded by (seed, index, stream): the same seed and index give the same
  /// world whatever the supervisor, and the same decisions give bit-identical missions.
  /// dcm_unavailable from the link ends the mission (motors off, dcm_lost); other exceptions
  /// of the link propagate.
  arena_mission run_mission(dcm_link& dcm, std::size_t index, std::uint64_t seed,
                            const arena_run_options& options = {}) const;

 private:
  arena_scenario scenario_;
  arena_scenario after_;  // changed(scenario_)
  std::shared_ptr<const arena_map> map_;
};

/// A mission in a line of JSON: {"index", "outcome" ("dcm_lost" when the DCM went away),
/// "duration", "final_battery", "events" (how many), "dcm_errors"}.
nlohmann::json arena_mission_summary_json(const arena_mission& m);

}  // namespace musel
