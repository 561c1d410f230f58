#pragma once
/// Where a decision policy runs missions: the robot's mission simulator, the exact chain of a
/// costed plant (learn/qlearning.hpp), or any environment a user writes. Q-learning learns
/// over this interface, so the learner does not depend on any one environment.
#include <cstdint>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/policy/policy.hpp"

namespace musel {

/// One mission, from its first event to its end (for the robot: start_mission to a return, a
/// loss or a timeout).
struct mission_result {
  std::size_t index = 0;
  mission_outcome outcome = mission_outcome::returned;
  double duration = 0.0;       ///< mission time
  double final_battery = 1.0;  ///< battery level at the end (1 without a battery)
  /// Every event, in order (start_mission first), as ids of the environment's event table
  /// (simulator::events()).
  std::vector<event_id> events;
  /// The plant state after each event (parallel to `events`).
  std::vector<state_id> states;
  /// 1 where the model allowed the event at the state it was in (parallel to `events`).
  std::vector<unsigned char> modelled;
  /// Σ χ over the plant states entered by modelled events (the mission's performance).
  double performance = 0.0;
  std::size_t unmodelled = 0;  ///< events the model did not allow where they happened
  std::size_t decisions = 0;   ///< decisions asked of the policy
  std::size_t waits = 0;       ///< decisions where the policy enabled nothing
  /// True when the model's state could not take start_mission and was reset to the initial
  /// state first (after an unmodelled event stranded it).
  bool resynced = false;
};

/// A mission environment over a plant model: it reports events to the model and asks a
/// decision_policy at every decision (the calls of decision_policy's contract).
class mission_environment {
 public:
  virtual ~mission_environment() = default;
  /// The model the decisions refer to.
  virtual const automaton& plant() const = 0;
  /// Mission `index` under `p`, drawing from the streams of (seed, index), the model starting
  /// in (and updating) `state`.
  virtual mission_result run_mission(decision_policy& p, std::size_t index, std::uint64_t seed,
                                     state_id& state) const = 0;
};

/// The seed of stream `stream` of mission `mission` (splitmix64 of the three).
std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t mission, std::uint64_t stream);

}  // namespace musel
