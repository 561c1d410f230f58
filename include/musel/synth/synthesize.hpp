#pragma once
/// μ-optimal supervisor synthesis (docs/theory.md §4): the paper's recursive algorithm as
/// published, and exact policy iteration on the induced decision process.
#include <cstddef>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "musel/measure/measure.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

enum class synthesis_rule {
  /// Section IV as published: at every state with controllable events keep exactly the one
  /// whose target has the largest μᵏ, redistribute, re-solve, until the choice stops changing.
  /// Not always an improvement (docs/theory.md §4): the result says how far it is from optimal.
  paper,
  /// Exact policy iteration over every enabled set that contains the uncontrollable events.
  optimal,
};
/// "paper" or "optimal"; parse_synthesis_rule throws model_error on other names.
std::string to_string(synthesis_rule r);
synthesis_rule parse_synthesis_rule(const std::string& name);

struct synthesis_iteration;

struct synthesis_options {
  synthesis_rule rule = synthesis_rule::optimal;
  convention conv = convention::redistribute;
  /// Restrict `optimal` to exactly one enabled controllable event per state that has any
  /// (the action space of the paper's Theorem 4.2); solved exactly too.
  bool single = false;
  /// Let `optimal` disable every controllable event of a state without uncontrollable
  /// events (a deadlock; under redistribute θ(q) becomes 1 there). Off: at least one stays.
  bool allow_deadlock = false;
  /// A choice switches only when it improves the state's one-step value by more than this.
  double tolerance = 1e-9;
  /// Cap on policy evaluations; reaching it leaves converged false, with a warning.
  std::size_t max_iterations = 1000;
  /// For every policy evaluation; warm_start is set by synthesize (the previous μ). The
  /// certified error used is the smaller of measure.tolerance (default 1e-10) and a tenth of
  /// `tolerance`, so that solver noise cannot fake an improvement (for the evaluations that
  /// decide the result; earlier ones may be looser, see inexact_ratio).
  measure_options measure = [] {
    measure_options m;
    m.tolerance = 1e-10;
    return m;
  }();
  /// Inexact (modified) policy iteration for `optimal` when the evaluations are iterative (more
  /// than measure.direct_limit states under the automatic method): an evaluation whose policy
  /// will be improved again need not be certified to the full tolerance. The first evaluation is
  /// solved to inexact_ratio·‖χ‖∞/(1 − τ) (that ratio of μ's scale), each later one to
  /// inexact_ratio times the largest change of μ in the evaluation before (never looser than
  /// the one before, never tighter than the full tolerance). When an improvement step on an
  /// inexact μ changes nothing (or would revisit a policy), the same policy is evaluated again
  /// to the full tolerance before stopping, so the result, μ's certificate and the optimality
  /// certificate are those of exact policy iteration. 0: every evaluation to the full tolerance.
  double inexact_ratio = 1e-2;
  /// Policy iteration starts from this policy instead of the plant (rule optimal only; the paper's
  /// rule starts from the plant by definition and ignores it). It must fit the plant (validate()):
  /// synthesize throws model_error otherwise, whatever the rule. The result is the same optimum;
  /// fewer evaluations when the start is near it (an adaptive DCM re-synthesising after the
  /// costs moved a little). The start may lie outside the action space (a deadlock without
  /// allow_deadlock, several controllable events under single): the first improvement step then
  /// moves every such state into it, and may lose μ on the way, as the plant does under single.
  std::optional<state_feedback> initial_policy;
  /// Called after every evaluation with its row and μᵏ (for progress and tests).
  std::function<void(const synthesis_iteration&, std::span<const double>)> on_iteration;
};

/// One policy evaluation: k = 0 is the start policy (the plant with everything enabled, or
/// synthesis_options::initial_policy under rule optimal). Under inexact policy iteration a row
/// with changed = 0 after k = 0 is the re-evaluation of the same policy to the full tolerance.
struct synthesis_iteration {
  std::size_t k = 0;
  double mu_initial = 0.0;        ///< μᵏ at the initial state
  std::size_t changed = 0;        ///< states whose enabled set changed from k−1
  double largest_change = 0.0;    ///< ‖μᵏ − μᵏ⁻¹‖∞
  double largest_decrease = 0.0;  ///< max(0, maxq μᵏ⁻¹(q) − μᵏ(q)): > 0 means not monotone
  std::size_t solver_iterations = 0;
  /// The certified error of this evaluation's μ (looser than the final one while inexact).
  double error_bound = 0.0;
  double solve_seconds = 0.0;    ///< the evaluation
  double improve_seconds = 0.0;  ///< the improvement step that produced this policy
};

struct synthesis_result {
  synthesis_rule rule = synthesis_rule::optimal;
  convention conv = convention::redistribute;
  bool single = false;
  bool allow_deadlock = false;
  /// True when policy iteration started from synthesis_options::initial_policy.
  bool warm_started = false;
  std::vector<synthesis_iteration> iterations;
  /// μ of the final policy for every plant state.
  std::vector<double> mu;
  state_feedback policy;
  /// True when the rule stopped by itself (no choice changed) within max_iterations.
  bool converged = false;
  /// The largest one-step improvement any single state could still make over the whole
  /// action space of `optimal` (with this run's single/allow_deadlock), given μ: a
  /// certificate of optimality when ≤ tolerance. For `paper` it measures the gap.
  double certificate = 0.0;
  state_id certificate_state = no_state;
  solve_report last_solve;
  std::vector<std::string> warnings;
};

/// Synthesises a supervisor for `plant` (with valid event costs) by the chosen rule and
/// convention. A plant without controllable events gives the permissive supervisor after one
/// evaluation. Throws model_error for invalid costs or an initial_policy that does not fit.
///
///     synthesis_result r = synthesize(g);                     // optimal, redistribute
///     closed_loop cl = apply(g, r.policy, r.conv);
synthesis_result synthesize(const automaton& plant, const synthesis_options& options = {});

/// μ of the closed loop of `f` on `plant`, for every plant state.
measure_result evaluate(const automaton& plant, const state_feedback& f, convention c,
                        const measure_options& options = {});

/// The largest one-step improvement over all states and choices of the action space given by
/// `options` (conv, single, allow_deadlock), for the value vector `mu`: max over states q and
/// feasible enabled sets E of Q(q, E) − μ(q). Also reports where it occurs.
struct improvement_bound {
  double value = 0.0;
  state_id state = no_state;
};
improvement_bound largest_improvement(const automaton& plant, std::span<const double> mu,
                                      const synthesis_options& options);

/// The same over the states [0, rows) only: for a block of rows followed by ghost states
/// (targets owned elsewhere, without transitions), as the distributed engine holds them.
improvement_bound largest_improvement(const automaton& plant, std::span<const double> mu,
                                      const synthesis_options& options, std::size_t rows);

/// One improvement step of policy iteration under options.rule (with its conv, single,
/// allow_deadlock and tolerance) at the states [0, rows) of `plant`, given μ of every state:
/// `next` becomes `current` (one flag per transition) with the actions that improve by more
/// than the tolerance switched, exactly as synthesize() steps; returns how many states changed.
/// Throws model_error when mu or current does not fit the plant.
///
///     std::size_t changed = improve_policy(g, mu, current, next, options, g.num_states());
std::size_t improve_policy(const automaton& plant, std::span<const double> mu,
                           std::span<const unsigned char> current, std::vector<unsigned char>& next,
                           const synthesis_options& options, std::size_t rows);

}  // namespace musel
