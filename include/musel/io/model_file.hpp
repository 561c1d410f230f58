#pragma once
/// Model files: musel's YAML/JSON format (docs/model-format.md), libFAUDES .gen, DOT export.
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "musel/automaton/automaton.hpp"
#include "musel/compose/compose.hpp"
#include "musel/error.hpp"

namespace musel {

/// A χ override by pattern over composed state names: `*` matches any component state.
struct chi_override {
  std::string pattern;  ///< e.g. "dead|*|*"
  double chi = 0.0;
  diagnostic where;  ///< location in the model file, for errors
};

/// A cost on a composed state: π̃(state, event).
struct cost_entry {
  std::string state;
  std::string event;
  double cost = 0.0;
  diagnostic where;
};

/// A model as read from a file: components of one plant, sharing one event table.
struct model {
  std::string name;
  std::string source;  ///< the file it came from
  std::shared_ptr<event_table> events;
  std::vector<automaton> components;
  std::vector<chi_override> chi_overrides;
  std::vector<cost_entry> costs;
};

/// Reads a model, choosing the format by extension: .yaml/.yml/.json (musel), .gen
/// (libFAUDES). Throws parse_error with file:line:column diagnostics.
model read_model(const std::filesystem::path& file);
/// Parses musel YAML/JSON text; `source` names it in diagnostics.
model parse_model_yaml(const std::string& text, const std::string& source);

/// What apply_costs does with a transition that no entry gives a cost (docs/model-format.md,
/// "Event costs"): `error` (the default) refuses the table, naming the first such transition and
/// the count; `zero` gives them cost 0; `uniform` gives the missing transitions of a state an
/// equal share of what its given costs leave below 1 − θ, θ = 0.01 (identify's residue).
enum class missing_costs { error, zero, uniform };
std::string to_string(missing_costs m);
/// "error", "zero" or "uniform"; model_error otherwise.
missing_costs parse_missing_costs(const std::string& name);

/// The plant of a model: the single component, or the composition of all components, with
/// χ overrides and the model's costs applied (a `costs:` list that leaves transitions out is
/// handled by `missing`; `filled`, when given, gets how many it filled). Throws model_error (or
/// parse_error located in the model file) for overrides or costs that name no state or event.
automaton build_plant(const model& m, missing_costs missing = missing_costs::error,
                      std::size_t* filled = nullptr, const compose_options& options = {});

/// Reads a costs CSV (`state,event,cost`, header optional, `#` comments) into entries.
std::vector<cost_entry> read_costs_csv(const std::filesystem::path& file);
std::vector<cost_entry> parse_costs_csv(const std::string& text, const std::string& source);
/// Applies cost entries to g (state and event looked up by name). Throws parse_error at the
/// entry's location for unknown names, a cost on an undefined transition, or a duplicate entry;
/// a transition without an entry is handled by `missing`: with `error` a parse_error naming
/// `source` (the table's file; default: the file of the entries), the first such transition in
/// state order and how many there are. Returns the number of transitions that got a cost by
/// `missing` (0 with `error`).
std::size_t apply_costs(automaton& g, const std::vector<cost_entry>& costs,
                        missing_costs missing = missing_costs::error, std::string source = {});
/// The costs of g as `state,event,cost` CSV (a header line, then one row per transition),
/// readable by read_costs_csv. Throws model_error when g has no costs.
std::string to_costs_csv(const automaton& g);

/// Writes g as a one-component musel model (YAML, or JSON when the extension is .json).
std::string to_yaml(const automaton& g);
std::string to_json_model(const automaton& g);

/// Writes a file atomically (temporary file in the same folder, then rename): a failed
/// write never leaves a partial file behind. Throws std::runtime_error on I/O failure.
void write_file_atomically(const std::filesystem::path& file, const std::string& contents);
/// The same for contents too large to hold as one string: `produce` calls the sink with
/// consecutive pieces of the file; an exception it throws removes the temporary file and
/// propagates.
///
///     write_file_atomically(file, [&](const byte_sink& out) { out(data, size); });
using byte_sink = std::function<void(const void* data, std::size_t size)>;
void write_file_atomically(const std::filesystem::path& file,
                           const std::function<void(const byte_sink&)>& produce);

/// Writes g to `file`, format by extension: .yaml/.yml, .json, .gen, .dot.
void write_automaton(const automaton& g, const std::filesystem::path& file);

}  // namespace musel
