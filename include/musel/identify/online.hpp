#pragma once
/// The running estimate of the event costs that an adaptive DCM keeps as robots report
/// (docs/adaptation.md): identify()'s estimator (docs/theory.md §5) over the last W visits of
/// each state, and the (ε, δ) test that says when the costs in force no longer describe the
/// plant. The DCM wiring (issue 10) builds on these two pieces.
#include <cstdint>
#include <span>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/identify/identify.hpp"

namespace musel {

/// identify()'s estimator with forgetting: at every state only its last `window` visits count
/// (a sliding window; 0 keeps every visit, and then the costs equal identify()'s to the bit).
/// A window, rather than exponential forgetting, keeps each estimate a plain mean of n
/// independent outcomes, which is what Hoeffding's bound (and so the drift test) needs.
class online_estimator {
 public:
  /// Throws model_error unless 0 <= θ < 1.
  online_estimator(const automaton& plant, double theta, std::size_t window = 0);

  /// The event on transition `t` (an index into plant.transitions()) occurred at its source.
  void observe_transition(std::size_t t);
  /// Something the model does not allow happened at q (counted into θ(q), as identify() does).
  void observe_other(state_id q);

  const automaton& plant() const noexcept { return *plant_; }
  double theta() const noexcept { return theta_; }
  std::size_t window() const noexcept { return window_; }
  /// Every visit of q so far, and those the estimate rests on (at most the window).
  std::size_t visits(state_id q) const;
  std::size_t recent_visits(state_id q) const;
  /// The estimate of transition t (0 at an unvisited state).
  double estimate(std::size_t t) const;
  /// Costs for every transition, with the fallback at unvisited states.
  std::vector<double> costs(unvisited_fallback fallback) const;

 private:
  state_id source(std::size_t t) const;
  const automaton* plant_;
  double theta_;
  std::size_t window_;
  cost_estimator all_;  // window 0 only (with a window it sees nothing: the fallback)
  // window > 0: per state, a ring of the last outcomes (the transition's offset at its state,
  // or out_degree for "other"), and the counts of each transition among them.
  std::vector<std::size_t> visits_;
  std::vector<std::vector<std::uint32_t>> ring_;
  std::vector<std::uint32_t> in_window_;
};

struct drift_options {
  /// The change in a cost that matters: a redesign when some π̃(q, σ) moved by more than ε.
  double epsilon = 0.05;
  /// The chance of a false redesign in one test of a plant whose costs did not move.
  double delta = 0.05;
  /// States with fewer recent visits are not tested (and reported so).
  std::size_t min_visits = 200;
};

/// One state in a drift test.
struct state_drift {
  state_id state = 0;
  std::size_t visits = 0;  ///< recent visits the estimate rests on
  bool tested = false;     ///< visits >= min_visits
  /// max over the state's transitions of |estimate − cost in force|
  double statistic = 0.0;
  /// ε + the Hoeffding half-width at confidence 1 − δ, shared by the tested transitions
  double threshold = 0.0;
  bool drifted = false;  ///< statistic > threshold
};

struct drift_report {
  std::vector<state_drift> states;  ///< every state with a transition
  std::size_t tested = 0;           ///< states tested
  std::size_t transitions_tested = 0;
  bool redesign = false;  ///< some tested state drifted
};

/// Tests every state with enough recent visits against `costs_in_force` (one per transition).
/// With m the tested transitions and n(q) the recent visits of q, the threshold at q is
/// ε + (1 − θ)·sqrt(ln(2m/δ) / (2 n(q))): if no cost moved by more than ε, the chance that some
/// state exceeds it is at most δ (Hoeffding and a union bound over the m transitions;
/// docs/adaptation.md). Throws model_error for a cost vector of the wrong size or options
/// out of range (ε ≥ 0, 0 < δ < 1).
drift_report test_drift(const online_estimator& estimate, std::span<const double> costs_in_force,
                        const drift_options& options = {});

}  // namespace musel
