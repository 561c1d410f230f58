#pragma once
/// The mission simulator: a timed stochastic process (exponential encounters, gamma durations,
/// a continuous battery drained per activity, gripper faults, fights won with a probability
/// that depends on the battery) that reports events to the discrete-event model and asks a
/// policy for every decision. The model only sees events; the simulator never reads Π̃.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/policy/environment.hpp"
#include "musel/policy/policy.hpp"
#include "musel/robot/scenario/scenario.hpp"

namespace musel {

/// An unmodelled event, aggregated over a run: `event` happened `count` times while the model
/// was in `state`, which does not allow it.
struct unmodelled_count {
  state_id state = 0;
  event_id event = 0;
  std::size_t count = 0;
};

struct run_options {
  std::size_t missions = 400;
  /// Mission i draws from streams seeded by (seed, i): the same seed and index give the same
  /// world whatever the policy (common random numbers).
  std::uint64_t seed = 1;
  std::size_t first_mission = 0;
};

struct run_result {
  std::string policy;
  std::uint64_t seed = 0;
  std::vector<mission_result> missions;
  std::vector<unmodelled_count> unmodelled;  ///< sorted by count, largest first
  double seconds = 0.0;
};

/// Binds a scenario to a plant model by event names. The plant's state carries over from one
/// mission to the next within a run, as the model's mission cycle does (base, or a lost
/// state, then start_mission).
///
///     simulator sim(read_scenario("scenario.yaml"), plant);
///     uniform_policy null;
///     run_result r = sim.run(null, {.missions = 1200, .seed = 7});
class simulator final : public mission_environment {
 public:
  /// Throws model_error for an invalid scenario, a plant without initial state, or a scenario
  /// event name that the plant has with the wrong controllability. Events the plant lacks are
  /// still reported (they are unmodelled wherever they happen).
  simulator(scenario world, automaton plant);

  /// The scenario as given (with its change, if any).
  const scenario& world() const noexcept { return world_; }
  /// The world mission `index` runs in: world() before its change (or without one),
  /// changed(world()) from change->after_mission on. run() and run_mission() use it, so a run
  /// (or a caller running missions in order) meets the change at that mission index.
  const scenario& world_at(std::size_t index) const noexcept {
    return at_mission(world_, after_, index);
  }
  const automaton& plant() const noexcept override { return plant_; }
  /// The plant's event table, extended by any scenario event the plant lacks.
  const event_table& events() const noexcept { return *events_; }

  /// Runs missions first_mission .. first_mission + missions − 1 under `p`, the plant model
  /// starting from its initial state.
  run_result run(decision_policy& p, const run_options& options = {}) const;

  /// One mission with index `index` under `p`, the model starting in (and updating) `state`.
  mission_result run_mission(decision_policy& p, std::size_t index, std::uint64_t seed,
                             state_id& state) const override;

 private:
  scenario world_;
  scenario after_;  // changed(world_): the world from world_.change->after_mission on
  automaton plant_;
  std::shared_ptr<event_table> events_;
  std::vector<event_id> id_;  // scenario role -> event id (see simulator.cpp)
};

/// A run's events as trace text (docs/identify.md): comment lines `# key: value` from
/// `header`, then one mission per line, event names separated by spaces.
std::string traces_text(const run_result& r, const event_table& events,
                        const std::vector<std::pair<std::string, std::string>>& header = {});

}  // namespace musel
