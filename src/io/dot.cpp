// Graphviz DOT export of one automaton.
#include "musel/io/dot.hpp"

#include <unordered_map>

#include <fmt/format.h>

#include <string>
#include <string_view>

#include "musel/error.hpp"

namespace musel {

namespace {

// A DOT double-quoted string. Backslashes are escaped too, since DOT gives `\n`, `\l`, `\N`
// a meaning inside labels.
std::string quote(std::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (u < 0x20 || u == 0x7f) {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out + "\"";
}

// Text for a `//` comment line: no line breaks or other control characters.
std::string comment_text(std::string_view s) {
  std::string out;
  for (char c : s) out += static_cast<unsigned char>(c) < 0x20 || c == 0x7f ? ' ' : c;
  return out;
}

}  // namespace

std::string to_dot(const automaton& g, const dot_options& options) {
  if (!options.dashed.empty() && options.dashed.size() != g.num_transitions()) {
    throw model_error(fmt::format("to_dot: {} dashed flags given for {} transitions",
                                  options.dashed.size(), g.num_transitions()));
  }
  const event_table& ev = g.events();
  const bool costs = options.show_costs && g.has_costs();
  std::string out;
  out +=
      fmt::format("// {}: {} states, {} transitions\n",
                  g.name().empty() ? std::string("automaton") : "'" + comment_text(g.name()) + "'",
                  g.num_states(), g.num_transitions());
  out +=
      "// Legend: blue = good marked state (chi > 0), red = bad marked state (chi < 0),\n"
      "// double circle = marked, arrow from nowhere = initial state,\n"
      "// bold edge with '!' after the event = controllable, plain edge = uncontrollable,\n"
      "// dashed gray edge = disabled";
  out += costs ? ", '/ x' after the event = its cost.\n" : ".\n";
  out += fmt::format("digraph {} {{\n", quote(g.name().empty() ? "automaton" : g.name()));
  out += "  rankdir=LR;\n";
  out += "  node [shape=circle, fontname=\"Helvetica\"];\n";
  out += "  edge [fontname=\"Helvetica\"];\n";
  if (g.initial() != no_state) {
    out += "  __start [shape=point, style=invis, width=0, height=0, label=\"\"];\n";
  }
  for (state_id s = 0; s < g.num_states(); ++s) {
    std::string label = g.state_name(s);
    const double chi = g.chi(s);
    if (chi != 0.0) label += fmt::format("\nchi={}", chi);
    std::string attrs = fmt::format("label={}", quote(label));
    if (options.element_ids) attrs += fmt::format(", id=\"s-{}\"", s);
    if (g.marked(s)) attrs += ", shape=doublecircle";
    if (chi > 0.0)
      attrs += ", color=blue, fillcolor=\"#dbe8ff\", style=filled";
    else if (chi < 0.0)
      attrs += ", color=red, fillcolor=\"#ffdede\", style=filled";
    out += fmt::format("  s{} [{}];\n", s, attrs);
  }
  if (g.initial() != no_state) out += fmt::format("  __start -> s{};\n", g.initial());
  const auto all = g.transitions();
  for (state_id s = 0; s < g.num_states(); ++s) {
    for (const transition& t : g.out(s)) {
      const auto i = static_cast<std::size_t>(&t - all.data());
      const bool controllable = ev.controllable(t.event);
      std::string label = ev.name(t.event);
      if (controllable) label += '!';
      if (costs) label += fmt::format(" / {}", g.costs()[i]);
      std::string attrs = fmt::format("label={}", quote(label));
      if (options.element_ids) attrs += fmt::format(", id=\"t-{}-{}\"", s, t.event);
      const bool dashed = !options.dashed.empty() && options.dashed[i];
      if (dashed && controllable)
        attrs += ", style=\"dashed,bold\", color=gray, fontcolor=gray";
      else if (dashed)
        attrs += ", style=dashed, color=gray, fontcolor=gray";
      else if (controllable)
        attrs += ", style=bold";
      out += fmt::format("  s{} -> s{} [{}];\n", s, t.target, attrs);
    }
  }
  out += "}\n";
  return out;
}

std::string closed_loop_dot(const automaton& plant, const closed_loop& cl, bool show_costs) {
  const automaton& g = cl.loop;
  automaton_builder b(g.events_ptr(), g.name());
  for (state_id x = 0; x < g.num_states(); ++x) {
    b.add_state(g.state_name(x), g.chi(x));
    b.set_marked(x, g.marked(x));
  }
  if (g.initial() != no_state) b.set_initial(g.initial());
  const auto tr = g.transitions();
  const auto off = g.offsets();
  const auto cost = g.costs();
  for (state_id x = 0; x < g.num_states(); ++x)
    for (auto i = off[x]; i < off[x + 1]; ++i)
      b.add_transition(x, tr[i].event, tr[i].target, cost[i]);
  // Disabled transitions: to their plant target, or, in a product, to a node standing for it.
  std::unordered_map<state_id, state_id> stand_in;
  for (const auto& d : cl.disabled) {
    const transition& pt = plant.transitions()[d.plant_transition];
    state_id target = pt.target;
    if (!cl.on_plant_states) {
      auto [it, fresh] = stand_in.try_emplace(pt.target, 0);
      if (fresh) {
        it->second = b.add_state(plant.state_name(pt.target) + " (disabled)", plant.chi(pt.target));
        b.set_marked(it->second, false);
      }
      target = it->second;
    }
    b.add_transition(d.state, pt.event, target, plant.costs()[d.plant_transition]);
  }
  automaton display = std::move(b).build();
  dot_options options;
  options.show_costs = show_costs;
  options.dashed.assign(display.num_transitions(), false);
  for (const auto& d : cl.disabled) {
    std::size_t i = display.find_transition(d.state, plant.transitions()[d.plant_transition].event);
    if (i != automaton::npos) options.dashed[i] = true;
  }
  return to_dot(display, options);
}

}  // namespace musel
