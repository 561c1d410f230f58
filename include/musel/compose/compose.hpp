#pragma once
/// N-ary synchronous composition G1 ‖ … ‖ Gn, built on the fly from the initial state.
#include <functional>
#include <span>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/error.hpp"

namespace musel {

/// How the composition finds a tuple's state: automatic uses a dense array indexed by the
/// tuple when the components' state counts multiply to at most 2^27, a hash table otherwise.
/// Both give the same states in the same order (tests/test_compose.cpp checks it); `hash`
/// forces the table, for tests and measurements.
enum class compose_index { automatic, hash };

struct compose_options {
  /// Name each result state by its component states' names joined with `separator`.
  /// Off for very large products, where names would cost more than the automaton.
  bool name_states = true;
  std::string separator = "|";
  /// Stop with a compose_limit_error once the product would have more states than this
  /// (0: no limit but the 2^32 − 2 of a state_id). bytes_per_state() says what one costs.
  std::size_t max_states = 0;
  /// Called every 65536 states explored, with the states explored and found so far (for
  /// progress on a terminal).
  std::function<void(std::size_t explored, std::size_t found)> on_progress;
  compose_index index = compose_index::automatic;
};

/// The product passed compose_options::max_states: how far it got.
class compose_limit_error : public model_error {
 public:
  compose_limit_error(std::size_t limit, std::size_t explored, std::size_t found);
  std::size_t limit, explored, found;
};

/// What one state of a product of `arity` parts costs in memory while it is composed, about
/// (its tuple, χ, mark, row offset, hash slot, out-degree transitions and, with names, its
/// name): the basis of a --max-states default from the memory a machine has.
std::size_t bytes_per_state(std::size_t arity, double mean_out_degree, bool named);

/// The product and, for every result state, the tuple of component states it came from.
struct composition {
  automaton plant;
  std::size_t arity = 0;
  /// origin[s * arity + i] is the state of component i in result state s.
  std::vector<state_id> origin;
  std::span<const state_id> tuple(state_id s) const { return {origin.data() + s * arity, arity}; }
  /// Whether the dense index found the states (compose_index), for reports and tests.
  bool dense_index = false;
};

/// The event table of a product and, for each part, where its events went (`to_result[i][e]`
/// is part i's event e in `table`; `to_result` is empty when the parts share one table). Parts
/// with different tables are merged by name, checked as compose() documents below; the
/// distributed composition (musel::distributed) merges with the same function.
struct event_merge {
  event_table_ptr table;
  std::vector<std::vector<event_id>> to_result;
};
event_merge merge_events(std::span<const automaton* const> parts);

/// Synchronous composition: an event in several alphabets occurs only when all of those
/// components allow it; others interleave. Only accessible states are created. Parts with
/// different event tables are merged by event name; the parts whose alphabets hold an event
/// must agree on its controllability (an event that no alphabet holds is controllable if any
/// table says so). Marked iff all components are marked; χ is the sum of the components' χ,
/// clamped to [−1, 1]; costs are not carried (they belong to composed states).
/// Throws model_error, naming the event and the parts, when two alphabets disagree.
///
///     composition c = compose({&g1, &g2, &g3});   // the robot plant: 92 states
composition compose(std::span<const automaton* const> parts, const compose_options& options = {});
composition compose(std::initializer_list<const automaton*> parts,
                    const compose_options& options = {});

}  // namespace musel
