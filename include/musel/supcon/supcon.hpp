#pragma once
/// Supremal controllable and nonblocking sublanguage (Ramadge–Wonham supcon).
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"

namespace musel {

/// The supervisor automaton and, per supervisor state, the (plant, spec) pair it came from.
struct supcon_result {
  automaton supervisor;
  std::vector<state_id> plant_state;
  std::vector<state_id> spec_state;
  /// When the supervisor is empty: why, in one sentence. The chain of removals that forced the
  /// initial state out, by the uncontrollable events that lead from it to where the
  /// specification refuses an uncontrollable event of the plant (or to a state that cannot
  /// reach a marked one): "the initial state (idle|empty) can reach, by uncontrollable
  /// events, (down|full) --break--> ..., where the specification refuses the plant's
  /// uncontrollable event 'b'". Empty when the supervisor is not.
  std::string why_empty;
};

/// supcon(G, K): the trim automaton marking the supremal controllable sublanguage of
/// Lm(G) ∩ Lm(K) with respect to L(G). Events of G that K does not mention are self-looped in
/// K. Controllability is taken from the plant's event table (as libFAUDES's SupCon; see
/// controllability_mismatch for a spec that says otherwise). Empty (no states) when the
/// supremal sublanguage is empty. Throws model_error when K uses an event G does not have.
///
///     supcon_result s = supcon(factory, buffer_spec);   // 12 states, 24 transitions
supcon_result supcon(const automaton& plant, const automaton& spec);

/// The first event of K's alphabet whose controllability K's own event table declares
/// otherwise than G's, as a sentence ("event 'x' is uncontrollable in the specification but
/// controllable in the plant; ..."), or "" when they agree. A K whose table makes no event of
/// its alphabet controllable (a plain libFAUDES generator, a spec that only lists events)
/// declares no controllability and agrees; so does a K sharing G's table. `musel supcon` refuses
/// a mismatch with both files named.
std::string controllability_mismatch(const automaton& plant, const automaton& spec);

}  // namespace musel
