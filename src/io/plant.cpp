// From a model file to the plant: reading by extension, composition, χ overrides, costs.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "musel/compose/compose.hpp"
#include "musel/io/binary_plant.hpp"
#include "musel/io/gen.hpp"
#include "musel/io/model_file.hpp"
#include "util/files.hpp"

namespace musel {

namespace {

std::string lower_extension(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

std::string read_text(const std::filesystem::path& file) {
  return detail::read_file(file, "the model file");
}

// The same automaton over a given event table (one with the same events by id).
automaton with_events(const automaton& g, event_table_ptr events) {
  automaton::parts p;
  p.name = g.name();
  p.events = std::move(events);
  p.alphabet.resize(p.events->size(), 0);
  for (event_id e : g.alphabet()) p.alphabet[e] = 1;
  p.offsets.assign(g.offsets().begin(), g.offsets().end());
  p.transitions.assign(g.transitions().begin(), g.transitions().end());
  p.costs.assign(g.costs().begin(), g.costs().end());
  p.chi.assign(g.chi().begin(), g.chi().end());
  p.marked.resize(g.num_states());
  for (state_id s = 0; s < g.num_states(); ++s) p.marked[s] = g.marked(s) ? 1 : 0;
  if (g.has_state_names()) p.names = g.state_names();
  p.initial = g.initial();
  return automaton::from_parts(std::move(p));
}

std::vector<std::string_view> split_pattern(std::string_view pattern) {
  std::vector<std::string_view> parts;
  while (true) {
    std::size_t bar = pattern.find('|');
    parts.push_back(pattern.substr(0, bar));
    if (bar == std::string_view::npos) return parts;
    pattern.remove_prefix(bar + 1);
  }
}

diagnostic located(const diagnostic& where, std::string message) {
  diagnostic d = where;
  d.message = std::move(message);
  return d;
}

// Applies the χ overrides in order; a later one wins where several match.
void apply_chi_overrides(automaton& plant, const std::vector<const automaton*>& parts,
                         const std::vector<state_id>& origin, const model& m) {
  const std::size_t arity = parts.size();
  for (const chi_override& o : m.chi_overrides) {
    auto pattern = split_pattern(o.pattern);
    if (pattern.size() != arity) {
      std::vector<std::string> names;
      for (const automaton* a : parts) names.push_back(a->name().empty() ? "?" : a->name());
      throw parse_error(
          located(o.where, fmt::format("chi pattern '{}' has {} component{}, the plant has {} ({})",
                                       o.pattern, pattern.size(), pattern.size() == 1 ? "" : "s",
                                       arity, fmt::join(names, "|"))));
    }
    // Resolve each part to a component state (or any), so that typos are caught by name.
    std::vector<state_id> wanted(arity, no_state);
    for (std::size_t i = 0; i < arity; ++i) {
      if (pattern[i] == "*") continue;
      auto s = parts[i]->find_state(pattern[i]);
      if (!s) {
        const std::string part(pattern[i]);
        std::string who = parts[i]->name().empty() ? fmt::format("component {}", i + 1)
                                                   : fmt::format("'{}'", parts[i]->name());
        throw parse_error(
            located(o.where, fmt::format("chi pattern '{}': {} has no state '{}'{}", o.pattern, who,
                                         part, did_you_mean(part, parts[i]->state_names()))));
      }
      wanted[i] = *s;
    }
    bool matched = false;
    for (state_id s = 0; s < plant.num_states(); ++s) {
      bool match = true;
      for (std::size_t i = 0; i < arity && match; ++i)
        match = wanted[i] == no_state || wanted[i] == origin[s * arity + i];
      if (!match) continue;
      plant.set_chi(s, o.chi);
      matched = true;
    }
    if (!matched) {
      throw parse_error(located(
          o.where,
          fmt::format("chi pattern '{}' matches no reachable state of the plant", o.pattern)));
    }
  }
}

}  // namespace

model read_model(const std::filesystem::path& file) {
  const std::string ext = lower_extension(file);
  if (ext == ".yaml" || ext == ".yml" || ext == ".json") {
    return parse_model_yaml(read_text(file), file.string());
  }
  if (ext == ".gen") {
    automaton g = read_gen(file.string());
    model m;
    m.source = file.string();
    m.name = g.name();
    m.events = std::make_shared<event_table>(g.events());
    m.components.push_back(with_events(g, m.events));
    return m;
  }
  if (ext == ".mbp") {
    // An already composed plant: one component, its costs in the automaton, no overrides.
    automaton g = read_binary_plant(file);
    model m;
    m.source = file.string();
    m.name = g.name();
    // The reader made this table for g alone; the model owns it as its (mutable) table.
    m.events = std::const_pointer_cast<event_table>(g.events_ptr());
    m.components.push_back(std::move(g));
    return m;
  }
  throw parse_error(diagnostic{
      file.string(), 0, 0,
      fmt::format("unknown model format '{}' (known: .yaml, .yml, .json, .gen, .mbp)", ext)});
}

automaton build_plant(const model& m, missing_costs missing, std::size_t* filled,
                      const compose_options& options) {
  if (m.components.empty()) throw model_error("the model has no automata");
  std::vector<const automaton*> parts;
  for (const automaton& a : m.components) parts.push_back(&a);

  automaton plant;
  std::vector<state_id> origin;
  if (parts.size() == 1) {
    plant = m.components.front();
    if (plant.name().empty()) plant.set_name(m.name);
    origin.resize(plant.num_states());
    for (state_id s = 0; s < plant.num_states(); ++s) origin[s] = s;
  } else {
    composition c = compose(std::span<const automaton* const>(parts), options);
    plant = std::move(c.plant);
    origin = std::move(c.origin);
    std::vector<std::string> names;
    for (const automaton* a : parts) names.push_back(a->name());
    plant.set_name(m.name.empty() ? fmt::format("{}", fmt::join(names, "||")) : m.name);
  }
  apply_chi_overrides(plant, parts, origin, m);
  std::size_t n = 0;
  if (!m.costs.empty()) n = apply_costs(plant, m.costs, missing, m.source);
  if (filled) *filled = n;
  return plant;
}

}  // namespace musel
