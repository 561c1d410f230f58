// libFuzzer target for the musel model reader's JSON path (musel's streaming lexer): parse,
// build the plant, check the writers' round trip, and check the lexer against nlohmann-json:
// text it calls malformed nlohmann refuses too (but for its nesting limit), and a model it
// reads is valid JSON when the text is UTF-8.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "musel/io/dot.hpp"
#include "musel/io/model_file.hpp"

#include <nlohmann/json.hpp>

namespace {

bool valid_utf8(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const std::size_t n = c < 0x80         ? 1
                          : (c >> 5) == 6  ? 2
                          : (c >> 4) == 14 ? 3
                          : (c >> 3) == 30 ? 4
                                           : 0;
    if (n == 0 || i + n > s.size()) return false;
    for (std::size_t k = 1; k < n; ++k)
      if ((static_cast<unsigned char>(s[i + k]) >> 6) != 2) return false;
    i += n;
  }
  return true;
}

bool names_are_utf8(const musel::automaton& g) {
  if (!valid_utf8(g.name())) return false;
  for (const auto& n : g.events().names())
    if (!valid_utf8(n)) return false;
  for (musel::state_id s = 0; s < g.num_states(); ++s)
    if (!valid_utf8(g.state_name(s))) return false;
  return true;
}

bool same(const musel::automaton& a, const musel::automaton& b) {
  if (a.name() != b.name() || a.num_states() != b.num_states() ||
      a.num_transitions() != b.num_transitions() || a.initial() != b.initial() ||
      a.events().names() != b.events().names() || a.has_costs() != b.has_costs())
    return false;
  for (musel::event_id e = 0; e < a.events().size(); ++e)
    if (a.events().controllable(e) != b.events().controllable(e) ||
        a.in_alphabet(e) != b.in_alphabet(e))
      return false;
  for (musel::state_id s = 0; s < a.num_states(); ++s)
    if (a.state_name(s) != b.state_name(s) || a.chi(s) != b.chi(s) || a.marked(s) != b.marked(s))
      return false;
  for (std::size_t i = 0; i < a.num_transitions(); ++i) {
    if (!(a.transitions()[i] == b.transitions()[i])) return false;
    if (a.has_costs() && a.costs()[i] != b.costs()[i]) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > 64 * 1024) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  musel::model m;
  try {
    m = musel::parse_model_json(text, "fuzz.json");
  } catch (const musel::parse_error& e) {
    if (e.diagnostics().empty()) std::abort();
    const std::string& last = e.diagnostics().back().message;
    if (last.starts_with("malformed JSON") && last.find("nesting deeper") == std::string::npos &&
        nlohmann::json::accept(text))
      std::abort();  // the lexer refused valid JSON
    return 0;
  }
  if (valid_utf8(text) && !nlohmann::json::accept(text)) std::abort();  // accepted invalid JSON
  if (m.components.empty()) std::abort();
  // Keep products small: composition is exponential in the number of components.
  double product = 1;
  for (const auto& c : m.components) product *= static_cast<double>(c.num_states()) + 1;
  if (product > 4096) return 0;
  musel::automaton g;
  try {
    g = musel::build_plant(m);
  } catch (const musel::parse_error&) {
    return 0;
  } catch (const musel::model_error&) {
    return 0;
  }
  (void)musel::to_dot(g);
  if (g.num_states() > 0 && g.initial() == musel::no_state) return 0;
  const musel::automaton back =
      musel::build_plant(musel::parse_model_yaml(musel::to_yaml(g), "back.yaml"));
  if (!same(g, back)) std::abort();
  if (names_are_utf8(g)) {
    const musel::automaton json =
        musel::build_plant(musel::parse_model_json(musel::to_json_model(g), "back.json"));
    if (!same(g, json)) std::abort();
  }
  return 0;
}
