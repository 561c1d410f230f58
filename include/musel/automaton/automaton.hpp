#pragma once
/// Deterministic automata with CSR transition storage, χ weights, marking and event costs.
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "musel/automaton/array_store.hpp"
#include "musel/automaton/event_table.hpp"
#include "musel/fwd.hpp"

namespace musel {

/// One outgoing transition, as stored in CSR order (sorted by event within a state).
struct transition {
  event_id event;
  state_id target;
  friend bool operator==(const transition&, const transition&) = default;
};

/// A deterministic automaton G = (Q, Σ, δ, q0, Qm) with per-state χ ∈ [−1, 1] and, optionally,
/// an event cost π̃ per transition. The structure is immutable once built (use
/// automaton_builder); per-state weights, marking and costs can be changed afterwards.
///
///     for (const auto& t : g.out(s)) use(t.event, t.target);
class automaton {
 public:
  automaton();

  const std::string& name() const noexcept { return name_; }
  void set_name(std::string n) { name_ = std::move(n); }

  const event_table& events() const noexcept { return *events_; }
  const event_table_ptr& events_ptr() const noexcept { return events_; }
  /// The automaton's own alphabet (events it synchronises on): a subset of the event table.
  bool in_alphabet(event_id e) const { return e < alphabet_.size() && alphabet_[e] != 0; }
  /// Ids of the alphabet's events, ascending.
  std::vector<event_id> alphabet() const;

  std::size_t num_states() const noexcept { return chi_.size(); }
  std::size_t num_transitions() const noexcept { return transitions_.size(); }
  /// The initial state, or no_state for an automaton without one (for example an empty one).
  state_id initial() const noexcept { return initial_; }

  /// Outgoing transitions of s, sorted by event id.
  std::span<const transition> out(state_id s) const {
    const transition* t = transitions_.data();
    const std::uint64_t* o = offsets_.data();
    return {t + o[s], t + o[s + 1]};
  }
  /// δ(s, e), or no_state when undefined. O(log out-degree).
  state_id next(state_id s, event_id e) const;
  /// Index of the transition (s, e) in transitions()/costs(), or npos when undefined.
  std::size_t find_transition(state_id s, event_id e) const;
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);

  /// CSR arrays: transitions of state s are [offsets()[s], offsets()[s+1]).
  std::span<const std::uint64_t> offsets() const noexcept { return offsets_; }
  std::span<const transition> transitions() const noexcept { return transitions_; }

  double chi(state_id s) const { return chi_[s]; }
  std::span<const double> chi() const noexcept { return chi_; }
  /// Sets χ(s); throws model_error outside [−1, 1].
  void set_chi(state_id s, double value);
  bool marked(state_id s) const { return marked_[s] != 0; }
  void set_marked(state_id s, bool m) { marked_.writable()[s] = m ? 1 : 0; }
  /// The marking, one flag (0 or 1) per state.
  std::span<const unsigned char> marking() const noexcept { return marked_; }

  /// True when every transition carries an event cost π̃.
  bool has_costs() const noexcept { return !costs_.empty(); }
  /// Costs parallel to transitions(); empty when the automaton has none.
  std::span<const double> costs() const noexcept { return costs_; }
  /// Replaces all costs (size must be num_transitions(), or 0 to drop them).
  void set_costs(std::vector<double> costs);
  /// Sets the cost of one transition (creating a zero cost vector first if needed).
  void set_cost(std::size_t transition_index, double cost);
  /// Exchanges the costs with `costs` (size num_transitions(), or 0 to drop them), which
  /// receives the previous ones: a caller that rewrites every cost again and again (policy
  /// evaluation) reuses two buffers instead of allocating one each time.
  void swap_costs(std::vector<double>& costs);

  /// True when states carry names (otherwise state_name() gives the index as text).
  bool has_state_names() const noexcept { return !names_.empty(); }
  /// The state's name, or its index as decimal text when unnamed.
  std::string state_name(state_id s) const;
  /// The state called `name`, if any (builds a name index on first use).
  std::optional<state_id> find_state(std::string_view name) const;
  /// All state names (index text for unnamed automata).
  std::vector<std::string> state_names() const;
  /// The stored names, without copies: empty for an unnamed automaton.
  std::span<const std::string> state_names_view() const noexcept { return names_; }
  /// Replaces all state names (size num_states(), or empty to drop them).
  void set_state_names(std::vector<std::string> names);

  /// Number of marked states.
  std::size_t num_marked() const;

  /// The raw parts of an automaton, for algorithms that produce CSR directly
  /// (composition, trimming). from_parts() checks sizes, sortedness and determinism.
  struct parts {
    std::string name;
    event_table_ptr events;
    std::vector<unsigned char> alphabet;  // one flag per event of the table
    std::vector<std::uint64_t> offsets;   // num_states + 1
    std::vector<transition> transitions;  // sorted by event within each state
    std::vector<double> costs;            // empty or parallel to transitions
    std::vector<double> chi;
    std::vector<unsigned char> marked;
    std::vector<std::string> names;  // empty or one per state
    state_id initial = no_state;
  };
  /// Builds an automaton from raw CSR parts; throws model_error if they are inconsistent.
  static automaton from_parts(parts p);

  /// The CSR arrays, χ, marking and costs as read-only memory that `owner` keeps alive (a
  /// memory-mapped binary plant), used in place: nothing is copied. The checks are those of
  /// from_parts (events seen join the alphabet). Writing a borrowed array later (set_chi,
  /// set_marked, set_cost(s), swap_costs) copies that array first.
  struct borrowed_parts {
    std::string name;
    event_table_ptr events;
    std::vector<unsigned char> alphabet;
    std::span<const std::uint64_t> offsets;
    std::span<const transition> transitions;
    std::span<const double> costs;  // empty or parallel to transitions
    std::span<const double> chi;
    std::span<const unsigned char> marked;
    std::vector<std::string> names;
    state_id initial = no_state;
    std::shared_ptr<const void> owner;
  };
  static automaton from_borrowed(borrowed_parts p);
  /// True when the transitions are borrowed (the automaton reads a mapped file in place).
  bool borrows_storage() const noexcept { return transitions_.borrowed(); }

 private:
  friend class automaton_builder;
  template <class Parts>
  static automaton checked_shell(Parts& p);
  std::string name_;
  event_table_ptr events_;
  std::vector<unsigned char> alphabet_;
  detail::array_store<std::uint64_t> offsets_;
  detail::array_store<transition> transitions_;
  detail::array_store<double> costs_;
  detail::array_store<double> chi_;
  detail::array_store<unsigned char> marked_;
  std::vector<std::string> names_;
  state_id initial_ = no_state;
  mutable std::shared_ptr<const std::vector<std::pair<std::string_view, state_id>>> name_index_;
};

/// Collects states and transitions in any order and builds the CSR automaton.
///
///     automaton_builder b(events);
///     state_id s = b.add_state("idle", 0.2);
///     b.add_transition(s, a, t, 0.5);
///     automaton g = std::move(b).build();
class automaton_builder {
 public:
  explicit automaton_builder(event_table_ptr events, std::string name = {});

  /// Adds a state; name may be empty (then the automaton stays unnamed unless some state
  /// has a name). χ outside [−1, 1] throws model_error. Marked defaults to χ ≠ 0.
  state_id add_state(std::string name = {}, double chi = 0.0);
  void reserve(std::size_t states, std::size_t transitions);
  std::size_t num_states() const noexcept { return chi_.size(); }

  /// Adds δ(from, e) = to, with an optional cost. The event joins the alphabet.
  void add_transition(state_id from, event_id e, state_id to, std::optional<double> cost = {});
  /// Adds an event to the alphabet without a transition (it then blocks in composition).
  void add_to_alphabet(event_id e);
  void set_initial(state_id s);
  void set_chi(state_id s, double chi);
  /// Overrides the default marking (χ ≠ 0) of state s.
  void set_marked(state_id s, bool marked);

  /// Sorts into CSR form. Throws model_error on nondeterminism, naming the state, the event
  /// and both targets. A transition listed twice with the same target is kept once; a cost
  /// given for some transitions and not others leaves the others at cost 0.
  automaton build() &&;

 private:
  struct pending {
    state_id from;
    event_id event;
    state_id to;
    double cost;
  };
  event_table_ptr events_;
  std::string name_;
  std::vector<pending> pending_;
  std::vector<double> chi_;
  std::vector<signed char> marked_;  // -1: default (χ ≠ 0)
  std::vector<std::string> names_;
  std::vector<unsigned char> alphabet_;
  bool any_name_ = false;
  bool any_cost_ = false;
  state_id initial_ = no_state;
};

}  // namespace musel
