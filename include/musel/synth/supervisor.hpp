#pragma once
/// Supervisors as data, and the closed loop S/G they make with a plant under a cost
/// convention (docs/theory.md §3).
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "musel/automaton/automaton.hpp"

namespace musel {

/// What happens to the cost of the events a supervisor disables at a state.
enum class convention {
  /// The paper's corrected Equation 15: π̃S(q,σ) = π̃G(q,σ)·T(q)/E(q) for every enabled σ,
  /// where E(q) is the enabled events' cost, so T(q) and θ(q) are unchanged. When E(q) = 0
  /// (nothing enabled, or only zero-cost events) there is nothing to scale: the state's
  /// enabled events keep cost 0 and θ(q) becomes 1 (the state leaves the model).
  redistribute,
  /// Fu, Ray and Lagoa (2004): a disabled event's cost stays at the state as a self-loop
  /// (the plant waits). The self-loop carries the event `disabled_event_name`, one per state
  /// with the summed cost of its disabled events, and only where that sum is positive.
  selfloop,
};
/// "redistribute" or "selfloop"; parse_convention throws model_error on other names.
std::string to_string(convention c);
convention parse_convention(const std::string& name);

/// The uncontrollable event that carries disabled costs under convention::selfloop.
inline constexpr std::string_view disabled_event_name = "(disabled)";

/// State feedback on a plant: a flag per plant transition (parallel to
/// plant.transitions()), true when the supervisor enables it. Uncontrollable transitions
/// must be enabled.
///
///     state_feedback f = permissive(g);   // the null supervisor: everything enabled
struct state_feedback {
  std::vector<bool> enabled;
  friend bool operator==(const state_feedback&, const state_feedback&) = default;
};

/// The supervisor that enables every transition of `plant`.
state_feedback permissive(const automaton& plant);

/// Throws model_error when `f` does not fit `plant` (size) or disables an uncontrollable
/// event (naming the state and the event).
void validate(const automaton& plant, const state_feedback& f);

/// The controllable events `f` enables at s, by ascending id.
std::vector<event_id> enabled_controllable(const automaton& plant, const state_feedback& f,
                                           state_id s);

/// A state where the plant has a controllable event, and the controllable events a feedback
/// enables there (by ascending id): what a policy file lists.
struct controlled_state {
  state_id state;
  std::vector<event_id> enabled;
};
/// Every controlled state of `plant` under `f`, by ascending state id.
std::vector<controlled_state> controlled_states(const automaton& plant, const state_feedback& f);

/// A state feedback from names: for each listed state, exactly the listed controllable
/// events stay enabled; states not listed keep every event. Throws model_error for unknown
/// or repeated states, events not defined at the state, or uncontrollable events listed.
///
///     state_feedback f = state_feedback_from_names(g, {{"q0", {"b"}}});
state_feedback state_feedback_from_names(
    const automaton& plant,
    const std::vector<std::pair<std::string, std::vector<std::string>>>& enabled);

/// A supervisor is state feedback on the plant, or an automaton run beside it (for example
/// a supcon result), synchronised on the events of its alphabet.
using supervisor = std::variant<state_feedback, automaton>;

/// One plant transition that the supervisor disables at a closed-loop state.
struct disabled_transition {
  state_id state;                ///< closed-loop state
  std::size_t plant_transition;  ///< index into plant.transitions()
};

/// The closed loop S/G: an ordinary automaton (disabled transitions removed, costs changed by
/// the convention) that measure() and the model writers take as they take any plant, and the
/// bookkeeping that ties it back to the plant.
struct closed_loop {
  automaton loop;
  convention conv = convention::redistribute;
  /// True when loop state i is plant state i (state feedback); false for a product with a
  /// supervisor automaton, whose states are named "plant|supervisor".
  bool on_plant_states = true;
  /// The plant state of every closed-loop state.
  std::vector<state_id> plant_state;
  /// For every closed-loop transition, the plant transition it comes from; automaton::npos for
  /// the self-loop of disabled costs under convention::selfloop.
  std::vector<std::size_t> plant_transition;
  /// Every (closed-loop state, plant transition) the supervisor disables.
  std::vector<disabled_transition> disabled;
};

/// The closed loop of state feedback on `plant` (same states, same ids). Throws model_error
/// when the plant's costs are invalid (see validate_costs) or `f` does not fit it.
///
///     closed_loop cl = apply(g, f, convention::redistribute);
///     double mu0 = measure(cl.loop).mu[cl.loop.initial()];
closed_loop apply(const automaton& plant, const state_feedback& f, convention c);

/// The closed loop of a supervisor automaton run beside `plant`: the accessible part of their
/// synchronous product, each state with its plant state's χ and costs, changed by the
/// convention over the events the supervisor allows there. Plant events outside the
/// supervisor's alphabet are always allowed; events are matched by name. Marked iff marked in
/// both. Throws model_error when the supervisor disables an uncontrollable event somewhere
/// (naming both states), uses an event the plant lacks, or either has no initial state.
closed_loop apply(const automaton& plant, const automaton& supervisor_automaton, convention c);

/// Either of the above.
closed_loop apply(const automaton& plant, const supervisor& s, convention c);

/// μ at the initial state of the closed loop of `s` on `costed_plant`. Throws model_error for
/// an empty closed loop.
double closed_loop_mu_initial(const automaton& costed_plant, const supervisor& s, convention c);

/// How two closed loops of the same plant compare along every string both can generate:
/// the pairs (x, y) of closed-loop states reached by a common string, from the initial pair.
struct dominance {
  std::size_t pairs = 0;          ///< pairs compared
  double largest_gain = 0.0;      ///< max over pairs of μa(x) − μb(y)
  double largest_loss = 0.0;      ///< max over pairs of μb(y) − μa(x)
  bool first_dominates = false;   ///< μa ≥ μb − tolerance on every pair
  bool second_dominates = false;  ///< μb ≥ μa − tolerance on every pair
};

/// Compares two closed loops (both from apply() on the same plant) state by state along common
/// strings, given μ of each loop. Throws model_error for loops without an initial state or
/// vectors of the wrong size.
dominance compare_closed_loops(const closed_loop& a, std::span<const double> mu_a,
                               const closed_loop& b, std::span<const double> mu_b,
                               double tolerance = 1e-9);

/// One closed loop of a comparison, with μ of every closed-loop state.
struct compared_loop {
  std::string name;
  std::string kind;  ///< "plant", "state feedback", "automaton", "synthesized"
  std::string file;  ///< where the supervisor came from (empty: none)
  closed_loop cl;
  std::vector<double> mu;
};

/// Closed loops of one plant side by side: each measured, every ordered pair compared.
struct loop_comparison {
  std::vector<compared_loop> loops;
  /// dominance[i][j]: loops[i] against loops[j] (the diagonal is left default).
  std::vector<std::vector<dominance>> pairs;
};

/// Measures each loop (its `mu` is filled in) and compares every pair along common strings.
/// Throws model_error naming a loop whose measure does not converge.
loop_comparison compare_loops(std::vector<compared_loop> loops, double tolerance = 1e-9);

}  // namespace musel
