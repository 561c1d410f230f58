#pragma once
/// The supervisor in the loop: at every decision of the simulated robot, a policy picks one of
/// the commands the robot offers, seeing only the model's state. The null supervisor (uniform
/// choice), state feedback from synthesis and an automaton supervisor run beside the plant are
/// provided; a learner (Q-learning) implements the same interface.
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

/// One decision the robot asks for. Event ids are those of simulator::events(), which extends
/// the plant's event table (plant events keep their ids; ids >= plant.events().size() are
/// events the model does not know).
struct decision {
  std::size_t mission = 0;
  double time = 0.0;         ///< mission time
  state_id plant_state = 0;  ///< the model's current (composed) plant state
  /// The commands the robot can execute now (for example proceed_to_supply and ignore_unit).
  std::span<const event_id> offered;
  /// Those of `offered` that the model defines at plant_state (normally all of them).
  std::span<const event_id> defined;
};

/// One event as the model saw it.
struct observed_step {
  std::size_t mission = 0;
  double time = 0.0;
  state_id from = 0;  ///< plant state before the event
  event_id event = 0;
  state_id to = 0;       ///< plant state after it (== from when unmodelled)
  bool modelled = true;  ///< false: the model does not allow the event at `from`
  bool decided = false;  ///< a command chosen by the policy (not a report of the robot)
};

enum class mission_outcome {
  returned,   ///< return_successfully: back at the base, robot reset
  destroyed,  ///< lose_fight: robot lost
  stranded,   ///< battery_dead: robot lost
  timeout,    ///< cut off after scenario::max_mission_time or max_mission_events
};
/// "returned", "destroyed", "stranded", "timeout".
std::string to_string(mission_outcome o);
inline bool robot_lost(mission_outcome o) {
  return o == mission_outcome::destroyed || o == mission_outcome::stranded;
}

/// Chooses the robot's commands. Calls, for each run: start_run once, then per mission
/// start_mission, observe for every event (including the chosen ones) interleaved with choose
/// at every decision, and end_mission.
class decision_policy {
 public:
  virtual ~decision_policy() = default;
  /// A short name for reports ("G", "S1", "S*", ...).
  virtual std::string name() const = 0;
  /// Before the first mission of a run: forget any tracked supervisor state.
  virtual void start_run() {}
  virtual void start_mission(std::size_t /*mission*/) {}
  /// One of d.offered, or nullopt to enable none of them (the robot then waits, draining its
  /// battery at the waiting rate, and asks again after the next event). `rng` is the decision
  /// stream of this mission, separate from the world's streams (common random numbers).
  virtual std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) = 0;
  virtual void observe(const observed_step& /*step*/) {}
  virtual void end_mission(std::size_t /*mission*/, mission_outcome /*outcome*/) {}
};

/// A uniformly random element of `options` drawn from rng (nullopt when empty); the one way
/// every built-in policy breaks ties, so runs reproduce across policies.
std::optional<event_id> uniform_choice(std::span<const event_id> options, std::mt19937_64& rng);

/// The null supervisor (the open plant): every offered command with equal probability, as the
/// paper assumes for identification.
class uniform_policy final : public decision_policy {
 public:
  explicit uniform_policy(std::string name = "G") : name_(std::move(name)) {}
  std::string name() const override { return name_; }
  std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) override;

 private:
  std::string name_;
};

/// State feedback on the plant (from synthesize(), or a policy JSON): the offered commands it
/// enables at the current plant state, with equal probability. An offered command the model
/// does not define at the state is outside what the supervisor can judge and stays enabled.
class feedback_policy final : public decision_policy {
 public:
  /// Keeps a copy of the plant. Throws model_error when `f` does not fit `plant`.
  feedback_policy(const automaton& plant, state_feedback f, std::string name);
  std::string name() const override { return name_; }
  std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) override;

 private:
  automaton plant_;
  state_feedback f_;
  std::string name_;
};

/// An automaton supervisor (a supcon result, say) run beside the plant: it follows every event
/// of its alphabet and enables an offered command when it is outside its alphabet or defined
/// at its current state. Events are matched by name. An event of its alphabet that it cannot
/// follow leaves its state unchanged (counted in desynchronisations()); at the first event of
/// a mission it restarts from its initial state when that is the only way to follow.
class automaton_policy final : public decision_policy {
 public:
  /// Keeps a copy of the supervisor; `plant_events` is the table whose ids the simulator
  /// reports (simulator::events()).
  automaton_policy(const event_table& plant_events, automaton supervisor, std::string name);
  std::string name() const override { return name_; }
  void start_run() override;
  void start_mission(std::size_t mission) override;
  std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) override;
  void observe(const observed_step& step) override;

  state_id supervisor_state() const noexcept { return state_; }
  std::size_t desynchronisations() const noexcept { return desync_; }
  const automaton& supervisor() const noexcept { return sup_; }

 private:
  bool allows(event_id plant_event) const;
  automaton sup_;
  std::vector<event_id> map_;  // reported event id -> supervisor event id, or no_state
  std::string name_;
  state_id state_ = no_state;
  bool first_event_ = false;
  std::size_t desync_ = 0;
};

/// The policy that runs supervisor `s` on `plant` in the loop: feedback_policy for state
/// feedback, automaton_policy for an automaton. `events` is simulator::events().
std::unique_ptr<decision_policy> make_policy(const automaton& plant, const event_table& events,
                                             const supervisor& s, std::string name);

}  // namespace musel
