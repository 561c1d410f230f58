#pragma once
/// Identification of the event costs π̃ from traces (docs/theory.md §5): replay through the model,
/// count visits N(q) and occurrences N(q, σ), estimate π̃(q, σ) = (1 − θ)·N(q, σ)/N(q), report
/// the Hoeffding accuracy reached, the unmodelled events and the unvisited states.
#include <cstddef>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/identify/traces.hpp"

namespace musel {

/// Hoeffding: the accuracy ε with P(|π̂ − π| ≥ ε) ≤ α after n samples,
/// ε = sqrt(ln(2/α) / (2n)); infinity for n = 0. Throws model_error unless 0 < α < 1.
///
///     hoeffding_epsilon(4612, 0.05);   // ≈ 0.02
double hoeffding_epsilon(std::size_t n, double alpha);
/// The samples that give accuracy ε with confidence 1 − α: ceil(ln(2/α) / (2ε²)).
///
///     hoeffding_visits(0.02, 0.05);    // 4612
std::size_t hoeffding_visits(double epsilon, double alpha);

/// What an unvisited state gets.
enum class unvisited_fallback {
  uniform,  ///< (1 − θ)/k on each of its k defined events (the paper's equal split)
  zero,     ///< cost 0 on every event: θ(q) = 1, the state leaves the model
};
/// "uniform" or "zero"; parse_unvisited_fallback throws model_error on other names.
std::string to_string(unvisited_fallback f);
unvisited_fallback parse_unvisited_fallback(const std::string& name);

/// The recursive estimator of docs/theory.md §5, one observation at a time:
/// π̃ ← π̃ + (1/N(q))·((1 − θ)·[σ occurred] − π̃) for every event σ defined at q. An
/// unmodelled event or an exit (the end of a walk) at q counts as a visit where no defined
/// event occurred, so it raises θ(q) above θ.
class cost_estimator {
 public:
  /// Throws model_error unless 0 <= θ < 1.
  cost_estimator(const automaton& plant, double theta);

  /// The event on transition `t` (an index into plant.transitions()) occurred at its source.
  void observe_transition(std::size_t t);
  /// Something the model does not allow (or the end of a walk) happened at q.
  void observe_other(state_id q);
  /// Drops every observation at q, as if it had never been visited.
  void forget(state_id q);

  double theta() const noexcept { return theta_; }
  std::size_t visits(state_id q) const { return visits_[q]; }
  std::size_t count(std::size_t t) const { return counts_[t]; }
  /// The current estimate for transition t (0 at an unvisited state).
  double estimate(std::size_t t) const { return estimate_[t]; }
  /// Costs for every transition, with the fallback at unvisited states.
  std::vector<double> costs(unvisited_fallback fallback) const;

 private:
  const automaton* plant_;
  double theta_;
  std::vector<std::size_t> visits_;
  std::vector<std::size_t> counts_;
  std::vector<double> estimate_;
};

struct identify_options {
  /// The residue every state keeps for events outside the model (docs/identify.md).
  double theta = 0.01;
  /// Confidence 1 − α of the reported Hoeffding accuracies.
  double alpha = 0.05;
  /// false: the lines are consecutive missions of one run and the model's state carries over
  /// from line to line (the simulator's traces). true: each line is a walk from the initial
  /// state and its end is an exit from the model, counted at the state where it ends (the
  /// traces of sample_walks; use θ = 0 there, the exits estimate the residue).
  bool restart_each_line = false;
  unvisited_fallback fallback = unvisited_fallback::uniform;
  /// Entries whose convergence is recorded (state name, event name); empty: the
  /// auto_track most visited transitions at states with two or more events.
  std::vector<std::pair<std::string, std::string>> track;
  std::size_t auto_track = 6;
};

/// The convergence of one entry π̃(q, σ): its estimate after chosen visits of q (every one of
/// the first 100, then about 1% apart, and the last).
struct entry_history {
  state_id state = 0;
  event_id event = 0;
  std::size_t transition = 0;
  std::vector<std::size_t> visits;  ///< N(q) at the sample
  std::vector<std::size_t> step;    ///< events replayed so far at the sample
  std::vector<double> estimate;
};

/// An event the model does not allow at a state: counted into θ(q), never an error.
struct unmodelled_event {
  state_id state = 0;
  std::string event;
  std::size_t count = 0;
  bool in_alphabet = false;  ///< the model knows the event (just not at this state)
  int first_line = 0;        ///< where it first happened
};

struct identification {
  /// The plant with the identified costs (the fallback at unvisited states).
  automaton plant;
  double theta = 0.0;
  double alpha = 0.05;
  std::size_t missions = 0;
  std::size_t events = 0;  ///< events replayed
  /// Lines whose first event the carried-over state could not take while the initial state
  /// could: the replay restarted there from the initial state.
  std::size_t resyncs = 0;
  std::vector<std::size_t> visits;  ///< N(q), per state
  std::vector<std::size_t> counts;  ///< N(q, σ), per transition
  std::vector<std::size_t> others;  ///< unmodelled events and exits, per state
  std::vector<double> epsilon;      ///< Hoeffding accuracy reached at each state (∞: none)
  std::vector<unmodelled_event> unmodelled;  ///< largest count first
  std::vector<state_id> unvisited;           ///< states never visited (they got the fallback)
  std::size_t unobserved = 0;  ///< transitions of visited states never seen (estimate 0)
  std::vector<entry_history> history;

  /// The least visited visited state, and its accuracy.
  std::size_t min_visits() const;
  double worst_epsilon() const;
};

/// Replays `traces` through `plant` and estimates its event costs. Throws model_error for a
/// plant without initial state, a θ outside [0, 1), or a tracked entry that names no
/// transition (with a "did you mean").
///
///     identification id = identify(plant, read_traces("traces.txt"));
///     write_file_atomically("costs.csv", to_costs_csv(id.plant));
identification identify(const automaton& plant, const std::vector<mission_trace>& traces,
                        const identify_options& options = {});

}  // namespace musel
