// Supervisor files: policy JSON (state feedback by names) and model files run as automata.
#include "musel/io/supervisor_file.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "util/files.hpp"

namespace musel {

namespace {

diagnostic locate(const std::string& text, const std::string& source, std::size_t byte,
                  std::string message) {
  int line = 1;
  int column = 1;
  for (std::size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return {source, line, column, std::move(message)};
}

std::vector<std::pair<std::string, std::vector<std::string>>> policy_names(
    const nlohmann::json& j, const std::string& source) {
  auto fail = [&](const std::string& m) { throw parse_error(diagnostic{source, 0, 0, m}); };
  if (!j.is_object() || !j.contains("enabled"))
    fail("a policy is a JSON object with an \"enabled\" member");
  const auto& en = j.at("enabled");
  if (!en.is_object()) fail("\"enabled\" must map state names to lists of events");
  std::vector<std::pair<std::string, std::vector<std::string>>> out;
  for (auto it = en.begin(); it != en.end(); ++it) {
    if (!it.value().is_array())
      fail(fmt::format("\"enabled\".\"{}\" must be a list of event names", it.key()));
    std::vector<std::string> events;
    for (const auto& e : it.value()) {
      if (!e.is_string())
        fail(fmt::format("\"enabled\".\"{}\" must be a list of event names", it.key()));
      events.push_back(e.get<std::string>());
    }
    out.emplace_back(it.key(), std::move(events));
  }
  return out;
}

}  // namespace

state_feedback parse_state_feedback_json(const automaton& plant, const std::string& text,
                                         const std::string& source) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw parse_error(locate(text, source, e.byte, "malformed JSON policy"));
  }
  return state_feedback_from_names(plant, policy_names(j, source));
}

nlohmann::ordered_json state_feedback_to_json(const automaton& plant, const state_feedback& f) {
  validate(plant, f);
  nlohmann::ordered_json enabled = nlohmann::ordered_json::object();
  // State names are unique: append to the ordered object's vector directly. Its operator[]
  // searches the keys linearly, which made a 10^6-state policy quadratic (it never finished).
  using object = nlohmann::ordered_json::object_t;
  auto& entries = static_cast<object::Container&>(enabled.get_ref<object&>());
  const std::vector<controlled_state> states = controlled_states(plant, f);
  entries.reserve(states.size());
  for (const controlled_state& c : states) {
    nlohmann::ordered_json names = nlohmann::ordered_json::array();
    for (event_id e : c.enabled) names.push_back(plant.events().name(e));
    entries.emplace_back(plant.state_name(c.state), std::move(names));
  }
  nlohmann::ordered_json j;
  j["enabled"] = std::move(enabled);
  return j;
}

std::string state_feedback_json(const automaton& plant, const state_feedback& f) {
  return state_feedback_to_json(plant, f).dump(2) + "\n";
}

supervisor read_supervisor(const automaton& plant, const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == ".json") {
    const std::string text = detail::read_file(file, "the supervisor file");
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (!j.is_discarded() && j.is_object() && j.contains("enabled") && !j.contains("automata"))
      return state_feedback_from_names(plant, policy_names(j, file.string()));
  }
  return build_plant(read_model(file));
}

supervisor parse_supervisor(const automaton& plant, const std::string& text,
                            const std::string& source) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_discarded() && j.is_object() && j.contains("enabled") && !j.contains("automata"))
    return state_feedback_from_names(plant, policy_names(j, source));
  return build_plant(parse_model_yaml(text, source));
}

}  // namespace musel
