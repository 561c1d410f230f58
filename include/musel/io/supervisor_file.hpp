#pragma once
/// Supervisor files (docs/model-format.md): a policy JSON, the state feedback that
/// `musel synthesize` writes, or any model file, run beside the plant as an automaton.
#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "musel/synth/supervisor.hpp"

namespace musel {

/// Reads a policy written by `musel synthesize --json` (or by hand): a JSON object whose
/// "enabled" member maps state names to lists of enabled controllable events, with the
/// meaning of state_feedback_from_names. Throws parse_error (located) for malformed JSON and
/// model_error for names that do not fit the plant.
state_feedback parse_state_feedback_json(const automaton& plant, const std::string& text,
                                         const std::string& source);

/// The policy JSON of `f` that parse_state_feedback_json (and read_supervisor, for a .json
/// file) reads back to `f`: {"enabled": {state: [events]}} for every state where the plant
/// has a controllable event, events by ascending id. Throws model_error when `f` does not fit.
std::string state_feedback_json(const automaton& plant, const state_feedback& f);
/// The same as a JSON value (for a larger document, as `musel synthesize --json` prints).
nlohmann::ordered_json state_feedback_to_json(const automaton& plant, const state_feedback& f);

/// Reads a supervisor from a file: a policy JSON (an object with "enabled" and no "automata")
/// as state feedback, otherwise a model file (the plant of that model) as an automaton
/// supervisor. Throws parse_error or model_error.
supervisor read_supervisor(const automaton& plant, const std::filesystem::path& file);
/// The same from text (`source` names it in diagnostics): a policy JSON, else a model in
/// musel's YAML or JSON. Throws parse_error or model_error.
supervisor parse_supervisor(const automaton& plant, const std::string& text,
                            const std::string& source);

}  // namespace musel
