#pragma once
/// Tabular Q-learning, the paper's comparison (docs/theory.md §7, docs/learning.md): the same
/// optimum as μ-selection, learnt from missions instead of computed from identified costs.
///
/// The table holds one value per (plant state, controllable event), that is per controllable
/// plant transition. The learner is a decision_policy: it runs in the mission simulator (or
/// on the exact Markov chain of a costed plant, chain_environment) and learns online. Rewards
/// are χ(q′) on entering q′; the continuation is discounted by T(q) = Σσ π̃(q, σ) at every
/// modelled event from q, so the fixed point is μ of the best single-choice policy under the
/// redistribute convention:
///
///     Q(s, a) = T(s) · μ*(δ(s, a)),   μ*(s) = χ(s) + max_a Q(s, a)   at a decision state s.
#include <cstdint>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/policy/environment.hpp"
#include "musel/policy/policy.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

/// One point of the learning curve.
struct qlearning_checkpoint {
  std::size_t missions = 0;  ///< missions learnt so far
  std::size_t events = 0;    ///< events seen so far
  /// Share of the block's decisions that explored (0 at the first checkpoint).
  double exploration = 0.0;
  /// μ at the initial state of the greedy policy's closed loop (redistribute, the costs given
  /// to q_learn).
  double mu_greedy = 0.0;
  /// Mean performance (Σ χ over the states entered) of the block's missions, exploration
  /// included; 0 at the first checkpoint (no missions yet).
  double mean_performance = 0.0;
  /// (μ* − mu_greedy)/|μ*| when μ* was given, else 0.
  double gap = 0.0;
};

struct qlearning_options {
  /// Missions to learn from, and the seed of their random streams (mission i of the run draws
  /// from the streams of (seed, i), as simulator::run does).
  std::size_t missions = 20000;
  std::uint64_t seed = 2006;
  /// A checkpoint (greedy μ, block performance) every this many missions, and one before the
  /// first mission.
  std::size_t checkpoint_every = 100;
  /// ε-greedy exploration, decaying per state (greedy in the limit with infinite
  /// exploration): the n-th decision at a state explores with probability
  /// ε = max(epsilon_min, epsilon_start · h/(h + n − 1)), h = epsilon_half_life (ε halves after
  /// h decisions there), choosing uniformly among the offered commands. The draws come from
  /// the mission's decision stream, so the seed fixes them.
  double epsilon_start = 1.0;
  double epsilon_half_life = 2000.0;
  double epsilon_min = 0.0;
  /// Learning rate of the n-th update of an entry (n = 1, 2, ...):
  /// α = (c/(c + n − 1))^ω with c = learning_rate_scale, ω = learning_rate_exponent: 1 for
  /// the first update, about 1 for the first c, then decaying like (c/n)^ω. An exponent in
  /// (0.5, 1] meets the Robbins–Monro conditions; 1 averages the noisy targets best once the
  /// bootstrap has settled (docs/learning.md shows why the default is 1).
  double learning_rate_exponent = 1.0;
  double learning_rate_scale = 10.0;
  /// Initial value of every entry.
  double initial_q = 0.0;
  /// "Within" μ*: gap ≤ target (relative, 0.05 is 5 %).
  double target = 0.05;
  /// Called after every checkpoint (for progress).
  std::function<void(const qlearning_checkpoint&)> on_checkpoint;
};

/// Throws model_error naming the option that is out of range.
void validate(const qlearning_options& o);

/// The learner. Decisions at a state where the model defines none of the offered commands (a
/// model mismatch) are uniform and not learnt from; it never answers "enable nothing".
///
///     q_learner q(sim.plant(), total_costs(id.plant), {});
///     state_id s = sim.plant().initial();
///     for (std::size_t i = 0; i < 1000; ++i) sim.run_mission(q, i, 7, s);
///     state_feedback f = q.greedy();
class q_learner final : public decision_policy {
 public:
  /// `plant` is the model the decisions refer to (simulator::plant()), `discount` T(q) per
  /// state (total_costs of the identified plant). Throws model_error for a discount vector of
  /// the wrong size or with values outside [0, 1), and for invalid options.
  q_learner(const automaton& plant, std::vector<double> discount, const qlearning_options& o,
            std::string name = "Q-learning");

  std::string name() const override { return name_; }
  /// Drops an unfinished decision (the table stays).
  void start_run() override;
  std::optional<event_id> choose(const decision& d, std::mt19937_64& rng) override;
  void observe(const observed_step& step) override;

  /// Off: no exploration and no updates (the greedy policy in the loop).
  void set_learning(bool on) { learning_ = on; }
  bool learning() const noexcept { return learning_; }
  /// ε of the schedule for the n-th decision at a state (n = 1, 2, ...).
  double epsilon_at(std::size_t n) const;
  /// Decisions taken, and those that explored, so far (counted while learning).
  std::size_t decisions() const noexcept { return decisions_total_; }
  std::size_t explorations() const noexcept { return explorations_; }

  /// Q of plant transition t (an index into plant.transitions()); controllable ones only are
  /// learnt, the others stay at initial_q.
  double q(std::size_t t) const { return q_[t]; }
  /// Updates of entry t so far.
  std::size_t updates(std::size_t t) const { return n_[t]; }
  /// Entries of the table: the controllable transitions of the plant.
  std::size_t table_size() const noexcept { return entries_; }
  /// Entries updated at least once.
  std::size_t visited_entries() const;
  /// Updates made so far (one per decision after the first).
  std::size_t total_updates() const noexcept { return total_updates_; }

  /// The greedy policy as state feedback on the plant: at every state with controllable
  /// events, the ones of largest Q stay enabled (all of them on a tie, as at a state never
  /// decided at), every uncontrollable event stays enabled.
  state_feedback greedy() const;

 private:
  automaton plant_;
  std::vector<double> discount_;
  qlearning_options o_;
  std::string name_;
  std::vector<double> q_;
  std::vector<std::size_t> n_;
  std::vector<unsigned char> controllable_;
  std::vector<std::size_t> decisions_;  // per state
  std::size_t entries_ = 0;
  std::size_t total_updates_ = 0;
  std::size_t decisions_total_ = 0;
  std::size_t explorations_ = 0;
  bool learning_ = true;
  // The decision being followed: its entry, the discounted χ collected since, the discount of
  // the next χ (through the current state's T) and that of the current state's value.
  std::size_t open_ = automaton::npos;
  double reward_ = 0.0;
  double scale_ = 1.0;
  double carry_ = 1.0;
  std::vector<std::size_t> candidates_;
  std::vector<event_id> choices_;
};

/// The exact Markov chain of a costed plant, as a mission environment with the simulator's
/// interface (tests, and a check of the learner on a model it can learn exactly). At a state
/// with controllable events the policy is offered all of them and picks one; the next event
/// is drawn among the picked one and the uncontrollable events with probability proportional
/// to their costs (the redistribute convention). The chain never leaves the model: the
/// residue θ enters only through the learner's discount T(q). A mission is `mission_length`
/// events; the state carries over to the next mission. A state without events ends the
/// mission and the next one starts from the initial state.
class chain_environment final : public mission_environment {
 public:
  /// Throws model_error for invalid costs, a plant without initial state or a zero length.
  chain_environment(automaton costed_plant, std::size_t mission_length);
  const automaton& plant() const noexcept override { return plant_; }
  std::size_t mission_length() const noexcept { return length_; }
  /// Mission `index` under `p` from `state` (updated), with the streams of (seed, index).
  mission_result run_mission(decision_policy& p, std::size_t index, std::uint64_t seed,
                             state_id& state) const override;

 private:
  automaton plant_;
  std::size_t length_;
};

struct qlearning_result {
  std::vector<qlearning_checkpoint> curve;
  state_feedback policy;    ///< the greedy policy after the last mission
  double mu_initial = 0.0;  ///< μ at the initial state of its closed loop
  std::size_t missions = 0;
  std::size_t events = 0;
  std::size_t table_size = 0;
  std::size_t visited_entries = 0;
  std::size_t updates = 0;
  /// The first checkpoint within options.target of μ*, and the first from which every later
  /// checkpoint is within (both empty without μ* or when never reached).
  std::optional<std::size_t> missions_to_target;
  std::optional<std::size_t> missions_to_stay;
  std::optional<double> mu_star;
  double seconds = 0.0;
};

/// Learns by Q-learning over options.missions missions of `env` (the robot's simulator, say), the
/// discount T(q) and the checkpoints' μ taken from `costed_plant` (the simulator's plant with
/// identified costs; same states and transitions). `mu_star`, when given, is μ* at the initial
/// state (from synthesize(costed_plant)) for the gaps. Deterministic for a given seed. Throws
/// model_error when the plants do not match or the costs are invalid.
///
///     qlearning_result q = q_learn(sim, id.plant, {.missions = 20000}, mu_star);
qlearning_result q_learn(const mission_environment& env, const automaton& costed_plant,
                         const qlearning_options& options = {}, std::optional<double> mu_star = {});
/// The same on the exact chain of `env.plant()` (whose costs give the discount and the μ).
qlearning_result q_learn(const chain_environment& env, const qlearning_options& options = {},
                         std::optional<double> mu_star = {});

/// The learning curve as CSV: `missions,events,exploration,mu_greedy,mean_performance,gap`.
std::string learning_curve_csv(const qlearning_result& r);

}  // namespace musel
