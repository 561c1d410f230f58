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
#include "musel/synth/supervisor.hpp"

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
  /// Forgets every visit of q so far (the supervisor in force changed what it enables there,
  /// so the old visits describe another closed loop); visits(q) restarts at 0 too.
  void forget(state_id q);

  const automaton& plant() const noexcept { return *plant_; }
  double theta() const noexcept { return theta_; }
  std::size_t window() const noexcept { return window_; }
  /// Every visit of q so far, and those the estimate rests on (at most the window).
  std::size_t visits(state_id q) const;
  std::size_t recent_visits(state_id q) const;
  /// The estimate of transition t (0 at an unvisited state).
  double estimate(std::size_t t) const;
  /// The same, for t a transition of state q (no search for its source).
  double estimate(state_id q, std::size_t t) const;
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
  /// For test_state_drift: how often a state is tested per window of its visits (k). Each
  /// test spends 1/k of the state's share of δ, so over any W visits of every state at most δ
  /// of the budget goes.
  std::size_t tests_per_window = 10;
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
  /// Against what: false, the costs in force (the design check); true, the reference sample
  /// observed under the supervisor in force (the drift test), of `reference_visits` visits.
  bool against_reference = false;
  std::size_t reference_visits = 0;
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

/// What the estimate should show at every visit while a supervisor runs: the closed loop's
/// per-visit frequencies under the costs in force (docs/adaptation.md, "Under a supervisor").
/// A disabled transition is never seen; an enabled one at q is scaled by T(q)/E(q), the
/// plant's cost mass at q over its enabled mass, as the redistribute convention does (and as
/// the selfloop convention looks to an observer, who never sees the waiting self-loop). The
/// controllable events of a state are pooled into one outcome: how the DCM splits a decision
/// among them is its own rule (and the robot's offer), not the environment's.
struct drift_baseline {
  std::vector<double> expected;         ///< per transition
  std::vector<unsigned char> pooled;    ///< per transition: part of its state's command outcome
  std::vector<unsigned char> disabled;  ///< per transition: not tested, never expected
  std::vector<double> scale;            ///< per state: T(q)/E(q) (1 with everything enabled)
  std::vector<std::uint32_t> outcomes;  ///< per state: the outcomes a test of it compares
  std::size_t total_outcomes = 0;       ///< M, over every state
};
/// The baseline of `policy` (none: the open plant) on `plant`, whose costs are those in force.
drift_baseline make_baseline(const automaton& plant, const state_feedback* policy);

/// One state's test for a DCM that tests states one at a time, each after every W/k of its
/// visits (docs/adaptation.md, "Testing as visits arrive"). Its threshold is ε + (1 − θ)·
/// sqrt(ln(2kM/δ) / (2 n(q))), M the outcomes of every state and m(q) those of q, so the test
/// spends α(q) = δ·m(q)/(kM) of the false-alarm budget (returned in `alpha`): testing every
/// state k times spends δ. Untested (too few recent visits): alpha 0.
struct state_test {
  state_drift drift;
  double alpha = 0.0;
};
state_test test_state_drift(const online_estimator& estimate, const drift_baseline& baseline,
                            state_id q, const drift_options& options);

/// The outcomes of the first `size` visits of each state since its reference last restarted:
/// what the closed loop in force showed there, the other sample of test_state_against_reference.
/// Frequencies carry the (1 − θ) of the estimate, so that the two compare as they are.
class reference_sample {
 public:
  /// Throws model_error unless 0 <= θ < 1 and size >= 1.
  reference_sample(const automaton& plant, double theta, std::size_t size);
  /// Takes transition t of state q (or "other" at q) while q's sample is not complete.
  void observe_transition(state_id q, std::size_t t);
  void observe_other(state_id q);
  void restart(state_id q);
  std::size_t size() const noexcept { return size_; }
  std::size_t visits(state_id q) const { return visits_[q]; }
  bool complete(state_id q) const { return visits_[q] >= size_; }
  double frequency(std::size_t t) const;  ///< of transition t, at its state

 private:
  const automaton* plant_;
  double theta_;
  std::size_t size_;
  std::vector<std::uint32_t> visits_;  // per state
  std::vector<std::uint32_t> counts_;  // per transition
  std::vector<state_id> source_;       // per transition
};

/// The drift test of a state whose costs in force were learned (docs/adaptation.md, "Two
/// samples"): the recent window against the reference sample observed under the same
/// supervisor, outcome by outcome as test_state_drift compares them (commands pooled, disabled
/// transitions left out). Two independent means of n and r visits differ by more than t with
/// chance at most 2·exp(−2t² / (1/n + 1/r)), so the threshold is ε + (1 − θ)·
/// sqrt(ln(2kM/δ)·(1/n + 1/r)/2) and the test spends the same α(q) = δ·m(q)/(kM). It needs no
/// model to be Markov: under a fixed supervisor in a world that does not change, both samples
/// come from the same missions' law. Untested while either sample is too small.
state_test test_state_against_reference(const online_estimator& estimate,
                                        const reference_sample& reference,
                                        const drift_baseline& baseline, state_id q,
                                        const drift_options& options);

/// The plant costs the estimate points to, for a redesign: at every state with at least
/// `min_visits` recent visits, the enabled transitions' estimates with the supervisor's scale
/// undone (π̂/scale(q)), the pooled commands keeping their shares of the pool as in force, the
/// disabled transitions their costs in force; elsewhere the costs in force.
std::vector<double> adapted_costs(const online_estimator& estimate, const drift_baseline& baseline,
                                  std::span<const double> costs_in_force, std::size_t min_visits);

}  // namespace musel
