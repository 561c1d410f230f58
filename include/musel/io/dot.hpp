#pragma once
/// Graphviz DOT export.
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/synth/supervisor.hpp"

namespace musel {

struct dot_options {
  /// Transitions drawn dashed (for example those a supervisor disables), as transition
  /// indices into g.transitions(); empty for none.
  std::vector<bool> dashed;
  bool show_costs = true;
  /// Give every node the id `s-<state id>` and every edge `t-<source id>-<event id>`, which
  /// Graphviz keeps as the ids of their SVG groups (the live view highlights by them).
  bool element_ids = false;
};

/// DOT text: good marked states (χ > 0) blue, bad ones (χ < 0) red, marked states doubled,
/// controllable events drawn with a tick (bold, `!` suffix), uncontrollable plain.
std::string to_dot(const automaton& g, const dot_options& options = {});

/// DOT text of the closed loop with the disabled transitions drawn dashed (at their plant
/// cost). For a product closed loop the target of a disabled transition is not a closed-loop
/// state; it is drawn as an extra node "<plant state> (disabled)".
std::string closed_loop_dot(const automaton& plant, const closed_loop& cl, bool show_costs = true);

}  // namespace musel
