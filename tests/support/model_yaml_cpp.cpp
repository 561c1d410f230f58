// The model reader as it was before issue 15 (yaml-cpp, a whole tree): kept for the tests only,
// which check that the streaming readers (src/io/model_yaml.cpp) give the same automata.
// The reader walks only the structure it expects and never recurses into values it does not
// know, so aliases (even cyclic ones) and deep nesting cannot make it loop or blow the stack;
// yaml-cpp itself bounds nesting depth while parsing.
#include <fmt/format.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "musel/io/model_file.hpp"
#include "support/model_yaml_cpp.hpp"

namespace musel {

namespace {

constexpr int format_version = 1;
// Past this many diagnostics the reader stops: the first ones are the useful ones.
constexpr std::size_t max_diagnostics = 20;

struct stop_reading {};  // unwinds to parse_model_yaml, which throws the collected diagnostics

std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Map:
      return "a map";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Scalar:
      return quote_for_message(n.Scalar());
    default:
      return "nothing";
  }
}

bool is_plain(const YAML::Node& n) {
  return n.Tag() == "?";
}

// Records where a document starts and ignores its content.
struct document_start : YAML::EventHandler {
  YAML::Mark mark = YAML::Mark::null_mark();
  bool seen = false;
  void OnDocumentStart(const YAML::Mark& m) override {
    mark = m;
    seen = true;
  }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
  void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                const std::string&) override {}
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {}
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {}
  void OnMapEnd() override {}
};

struct field {
  YAML::Node key;
  YAML::Node value;
};

// The keys of one map, checked against the allowed set.
class fields {
 public:
  const field* get(std::string_view name) const {
    for (const auto& [k, f] : items_)
      if (k == name) return &f;
    return nullptr;
  }
  std::vector<std::pair<std::string, field>> items_;
};

std::string join(const std::vector<std::string>& v) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
  return out;
}

struct transition_seen {
  state_id to;
  int line;
  std::optional<double> cost;
};

class reader {
 public:
  explicit reader(std::string source) : source_(std::move(source)) {}

  model read(const std::string& text) {
    YAML::Node doc = load(text);
    if (!doc.IsMap()) {
      fail(at(doc, fmt::format("a model file is a map with the keys musel, name, events and "
                               "automata; got {}",
                               describe(doc))));
    }
    fields top = keys(doc, {"musel", "name", "events", "automata", "chi", "costs"}, "");
    read_version(doc, top);

    model m;
    m.source = source_;
    m.events = std::make_shared<event_table>();
    if (const field* f = top.get("name")) {
      if (auto n = name(*f, "the model name")) m.name = *n;
    }

    const field* events = top.get("events");
    if (!events)
      report(at(doc, "missing key 'events' (the list of events, e.g. - {name: a})"));
    else
      read_events(*events, *m.events);

    const field* automata = top.get("automata");
    if (!automata) {
      report(at(doc, "missing key 'automata' (the list of automata of the plant)"));
    } else if (!automata->value.IsSequence() || automata->value.size() == 0) {
      fail(at(value_mark(*automata),
              automata->value.IsSequence()
                  ? std::string("the model has no automata: 'automata' needs at least one")
                  : fmt::format("expected a list of automata, got {}", describe(automata->value))));
    } else {
      components_ = automata->value.size();
      std::vector<std::pair<std::string, int>> names;
      for (const auto& a : automata->value) {
        auto g = read_automaton(a, m.events);
        if (!g) continue;
        if (!g->name().empty()) {
          auto it = std::find_if(names.begin(), names.end(),
                                 [&](const auto& p) { return p.first == g->name(); });
          if (it != names.end())
            report(at(a, fmt::format("duplicate automaton name '{}' (first used at line {})",
                                     g->name(), it->second)));
          names.emplace_back(g->name(), a.Mark().line + 1);
        }
        m.components.push_back(std::move(*g));
      }
    }

    if (const field* f = top.get("chi")) read_chi_overrides(*f, m.chi_overrides);
    if (const field* f = top.get("costs")) {
      read_costs(*f, *m.events, m.costs);
      if (component_costs_ && components_ == 1) {
        report(at(f->key,
                  "costs are given both on transitions and in the top-level 'costs:' list; "
                  "give them in one place"));
      }
    }
    if (!diagnostics_.empty()) throw stop_reading{};
    return m;
  }

  std::vector<diagnostic> take_diagnostics() { return std::move(diagnostics_); }

 private:
  // Locations --------------------------------------------------------------------------------

  diagnostic at(const YAML::Mark& mark, std::string message) const {
    diagnostic d{source_, 0, 0, std::move(message)};
    if (!mark.is_null()) {
      d.line = mark.line + 1;
      d.column = mark.column + 1;
    } else {
      d.line = 1;
      d.column = 1;
    }
    return d;
  }
  diagnostic at(const YAML::Node& n, std::string message) const {
    return at(n.Mark(), std::move(message));
  }
  // An empty value (`states:` with nothing after it) carries the mark of whatever follows,
  // so point at its key instead.
  static YAML::Mark value_mark(const field& f) {
    return f.value.IsNull() || f.value.Mark().is_null() ? f.key.Mark() : f.value.Mark();
  }

  void report(diagnostic d) {
    diagnostics_.push_back(std::move(d));
    if (diagnostics_.size() >= max_diagnostics) {
      diagnostics_.push_back(diagnostic{source_, 0, 0, "too many errors; stopping here"});
      throw stop_reading{};
    }
  }
  [[noreturn]] void fail(diagnostic d) {
    diagnostics_.push_back(std::move(d));
    throw stop_reading{};
  }

  // Loading ----------------------------------------------------------------------------------

  YAML::Node load(const std::string& text) {
    YAML::Node doc;
    document_start second;
    try {
      doc = YAML::Load(text);
      // YAML::LoadAll can loop forever on junk after a document (yaml-cpp 0.7), and Load
      // ignores whatever follows the first document; so look for a next one explicitly,
      // asking the parser for at most two documents.
      std::istringstream in(text);
      YAML::Parser parser(in);
      document_start first;
      if (!parser.HandleNextDocument(first) || !parser.HandleNextDocument(second))
        second.seen = false;
    } catch (const YAML::Exception& e) {
      fail(at(e.mark, "malformed YAML: " + e.msg));
    }
    if (doc.IsNull()) {
      fail(at(YAML::Mark::null_mark(),
              "empty model: expected a map with the keys musel, name, events and automata"));
    }
    if (second.seen) {
      fail(at(second.mark,
              "unexpected text after the end of the YAML document (a model file "
              "holds one document)"));
    }
    return doc;
  }

  // Checks a map's keys: unknown ones (with a hint) and repeated ones are errors.
  fields keys(const YAML::Node& map, std::initializer_list<std::string_view> allowed,
              std::string_view what) {
    fields out;
    std::vector<std::string> names(allowed.begin(), allowed.end());
    for (auto it = map.begin(); it != map.end(); ++it) {
      // Copies: the iterator hands out a temporary pair.
      const YAML::Node k = it->first;
      const YAML::Node v = it->second;
      if (!k.IsScalar()) {
        report(at(k, fmt::format("a key must be a name, got {}", describe(k))));
        continue;
      }
      const std::string& key = k.Scalar();
      if (std::find(names.begin(), names.end(), key) == names.end()) {
        std::string hint = did_you_mean(key, names);
        if (hint.empty()) hint = fmt::format(" (expected one of: {})", join(names));
        report(at(k, fmt::format("unknown key {}{}{}", quote_for_message(key),
                                 what.empty() ? "" : fmt::format(" in {}", what), hint)));
        continue;
      }
      if (const field* first = out.get(key)) {
        report(at(k, fmt::format("duplicate key '{}' (first given at line {})", key,
                                 first->key.Mark().line + 1)));
        continue;
      }
      out.items_.emplace_back(key, field{k, v});
    }
    return out;
  }

  // Scalars ----------------------------------------------------------------------------------

  std::optional<std::string> name(const YAML::Node& n, std::string_view what) {
    if (!n.IsScalar()) {
      report(at(n, fmt::format("expected {} (a name), got {}", what, describe(n))));
      return std::nullopt;
    }
    if (n.Scalar().empty()) {
      report(at(n, fmt::format("{} must not be empty", what)));
      return std::nullopt;
    }
    return n.Scalar();
  }
  std::optional<std::string> name(const field& f, std::string_view what) {
    if (f.value.IsNull()) {
      report(at(f.key, fmt::format("expected {} (a name) after '{}:'", what, f.key.Scalar())));
      return std::nullopt;
    }
    return name(f.value, what);
  }

  // A finite number. Quoted scalars are strings, not numbers (as in JSON).
  std::optional<double> number(const YAML::Node& n, std::string_view what) {
    const bool numeric_tag =
        is_plain(n) || n.Tag() == "tag:yaml.org,2002:float" || n.Tag() == "tag:yaml.org,2002:int";
    if (!n.IsScalar() || !numeric_tag) {
      report(at(n, fmt::format("expected a number for {}, got {}{}", what,
                               n.IsScalar() ? "the string " : "", describe(n))));
      return std::nullopt;
    }
    std::string_view text = n.Scalar();
    std::string lower;
    for (char c : text) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    if (lower.find("nan") != std::string::npos || lower.find("inf") != std::string::npos) {
      report(
          at(n, fmt::format("{} must be a finite number, got {}", what, quote_for_message(text))));
      return std::nullopt;
    }
    std::string_view digits = text;
    if (!digits.empty() && digits.front() == '+') digits.remove_prefix(1);
    double value = 0.0;
    auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
    if (ec == std::errc::result_out_of_range) {
      report(at(n, fmt::format("number {} for {} is out of range", quote_for_message(text), what)));
      return std::nullopt;
    }
    if (digits.empty() || ec != std::errc{} || ptr != digits.data() + digits.size() ||
        (digits.size() < text.size() && digits.front() == '-')) {
      report(at(n, fmt::format("expected a number for {}, got {}", what, quote_for_message(text))));
      return std::nullopt;
    }
    return value;
  }

  std::optional<bool> boolean(const YAML::Node& n, std::string_view what) {
    if (n.IsScalar() && (is_plain(n) || n.Tag() == "tag:yaml.org,2002:bool")) {
      const std::string& s = n.Scalar();
      if (s == "true" || s == "True" || s == "TRUE") return true;
      if (s == "false" || s == "False" || s == "FALSE") return false;
    }
    report(at(n, fmt::format("expected true or false for {}, got {}", what, describe(n))));
    return std::nullopt;
  }

  // A χ value in [−1, 1].
  std::optional<double> chi(const YAML::Node& n, std::string_view of) {
    auto v = number(n, "chi");
    if (v && !(*v >= -1.0 && *v <= 1.0)) {
      report(at(n, fmt::format("chi {} of {} is outside [-1, 1]", n.Scalar(), of)));
      return std::nullopt;
    }
    return v;
  }

  // An event cost in [0, 1).
  std::optional<double> cost(const YAML::Node& n) {
    auto v = number(n, "the cost");
    if (!v) return v;
    if (*v < 0.0) {
      report(at(n, fmt::format("cost {} is negative (event costs are in [0, 1))", n.Scalar())));
      return std::nullopt;
    }
    if (*v >= 1.0) {
      report(at(n, fmt::format("cost {} is not below 1 (event costs are in [0, 1))", n.Scalar())));
      return std::nullopt;
    }
    return v;
  }

  const YAML::Node* list(const field& f, std::string_view what) {
    if (f.value.IsSequence()) return &f.value;
    report(at(value_mark(f), fmt::format("expected a list of {} after '{}:', got {}", what,
                                         f.key.Scalar(), describe(f.value))));
    return nullptr;
  }

  std::optional<event_id> event(const YAML::Node& n, const event_table& events) {
    auto e = name(n, "an event");
    if (!e) return std::nullopt;
    if (auto id = events.find(*e)) return id;
    std::string hint = did_you_mean(*e, events.names());
    if (hint.empty()) hint = " (events are declared in the top-level 'events:' list)";
    report(at(n, fmt::format("unknown event {}{}", quote_for_message(*e), hint)));
    return std::nullopt;
  }

  // Parts ------------------------------------------------------------------------------------

  void read_version(const YAML::Node& doc, const fields& top) {
    const field* f = top.get("musel");
    if (!f) fail(at(doc, "missing format version: the file must start with 'musel: 1'"));
    const YAML::Node& v = f->value;
    int version = 0;
    bool ok = v.IsScalar() && is_plain(v);
    if (ok) {
      const std::string& s = v.Scalar();
      auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), version);
      ok = ec == std::errc{} && ptr == s.data() + s.size();
    }
    if (!ok) {
      fail(at(value_mark(*f), fmt::format("the format version 'musel:' must be the number {}, "
                                          "got {}",
                                          format_version, describe(v))));
    }
    if (version != format_version) {
      fail(at(v, fmt::format("unsupported model format version {} (this musel reads version {})",
                             version, format_version)));
    }
  }

  void read_events(const field& f, event_table& table) {
    const YAML::Node* list_node = list(f, "events");
    if (!list_node) return;
    std::unordered_map<std::string, int> first_line;
    for (const auto& item : *list_node) {
      std::optional<std::string> n;
      bool controllable = false;
      if (item.IsMap()) {
        fields f = keys(item, {"name", "controllable"}, "an event");
        if (const field* nf = f.get("name"))
          n = name(*nf, "an event name");
        else
          report(at(item, "an event needs a 'name'"));
        if (const field* cf = f.get("controllable")) {
          if (auto c = boolean(cf->value, "'controllable'")) controllable = *c;
        }
      } else if (item.IsScalar()) {
        n = name(item, "an event name");
      } else {
        report(at(item, fmt::format("expected an event ({{name: a, controllable: true}} or a "
                                    "name), got {}",
                                    describe(item))));
      }
      if (!n) continue;
      if (auto it = first_line.find(*n); it != first_line.end()) {
        report(at(item,
                  fmt::format("duplicate event '{}' (first declared at line {})", *n, it->second)));
        continue;
      }
      first_line.emplace(*n, item.Mark().line + 1);
      table.add(*n, controllable);
    }
  }

  std::optional<automaton> read_automaton(const YAML::Node& node,
                                          const std::shared_ptr<event_table>& events) {
    if (!node.IsMap()) {
      report(at(node, fmt::format("expected an automaton (a map with name, initial, states, "
                                  "transitions), got {}",
                                  describe(node))));
      return std::nullopt;
    }
    const std::size_t errors_before = diagnostics_.size();
    fields f = keys(node, {"name", "initial", "states", "alphabet", "transitions"}, "an automaton");
    std::string aname;
    if (const field* nf = f.get("name")) aname = name(*nf, "the automaton name").value_or("");
    const std::string label =
        aname.empty() ? std::string("the automaton") : "automaton '" + aname + "'";

    automaton_builder b(events, aname);
    rejected_states_.clear();
    states_known_ = false;  // without a state list, uses of states are not checked
    std::unordered_map<std::string, std::pair<state_id, int>> states;  // name -> id, line
    std::vector<std::string> state_names;
    const field* sf = f.get("states");
    if (!sf)
      report(at(node, fmt::format("{} has no 'states' list", label)));
    else if (const YAML::Node* sl = list(*sf, "states")) {
      for (const auto& item : *sl) read_state(item, label, b, states, state_names);
      states_known_ = true;
    }

    const field* init = f.get("initial");
    if (init) {
      if (auto n = name(*init, "the initial state")) {
        if (auto it = states.find(*n); it != states.end()) {
          b.set_initial(it->second.first);
        } else if (states_known_ && !rejected_states_.count(*n)) {
          report(
              at(init->value, fmt::format("unknown initial state {} in {}{}", quote_for_message(*n),
                                          label, did_you_mean(*n, state_names))));
        }
      }
    } else if (!states.empty()) {
      report(at(node, fmt::format("{} has no initial state (add 'initial: <state>')", label)));
    }

    if (const field* af = f.get("alphabet")) {
      if (const YAML::Node* al = list(*af, "event names")) {
        for (const auto& item : *al)
          if (auto e = event(item, *events)) b.add_to_alphabet(*e);
      }
    }

    if (const field* tf = f.get("transitions")) {
      if (const YAML::Node* tl = list(*tf, "transitions")) {
        std::unordered_map<std::uint64_t, transition_seen> seen;
        bool cost_reported = false;
        for (const auto& item : *tl)
          read_transition(item, label, *events, b, states, state_names, seen, cost_reported);
      }
    }
    if (diagnostics_.size() != errors_before) return std::nullopt;
    try {
      return std::move(b).build();
    } catch (const model_error& e) {
      report(at(node, e.what()));
      return std::nullopt;
    }
  }

  void read_state(const YAML::Node& item, const std::string& label, automaton_builder& b,
                  std::unordered_map<std::string, std::pair<state_id, int>>& states,
                  std::vector<std::string>& state_names) {
    std::optional<std::string> n;
    std::optional<double> value;
    std::optional<bool> marked;
    bool ok = true;
    if (item.IsMap()) {
      fields f = keys(item, {"name", "chi", "marked"}, "a state");
      if (const field* nf = f.get("name"))
        n = name(*nf, "a state name");
      else
        report(at(item, "a state needs a 'name'"));
      if (const field* cf = f.get("chi")) {
        value = chi(cf->value, n ? "state '" + *n + "'" : std::string("a state"));
        ok = ok && value.has_value();
      }
      if (const field* mf = f.get("marked")) {
        marked = boolean(mf->value, "'marked'");
        ok = ok && marked.has_value();
      }
    } else if (item.IsScalar()) {
      n = name(item, "a state name");
    } else {
      report(at(item, fmt::format("expected a state ({{name: idle, chi: 0.2}} or a name), got {}",
                                  describe(item))));
      return;
    }
    if (!n) return;
    if (!ok) {
      rejected_states_.insert(*n);  // known, so that uses of it do not pile up more errors
      return;
    }
    if (components_ > 1 && n->find('|') != std::string::npos) {
      rejected_states_.insert(*n);
      report(at(item, fmt::format("state name {} contains '|', which joins component state names "
                                  "in a composed plant",
                                  quote_for_message(*n))));
      return;
    }
    if (auto it = states.find(*n); it != states.end()) {
      report(at(item, fmt::format("duplicate state '{}' in {} (first declared at line {})", *n,
                                  label, it->second.second)));
      return;
    }
    state_id s = b.add_state(*n, value.value_or(0.0));
    if (marked) b.set_marked(s, *marked);
    states.emplace(*n, std::pair{s, item.Mark().line + 1});
    state_names.push_back(*n);
  }

  void read_transition(const YAML::Node& item, const std::string& label, const event_table& events,
                       automaton_builder& b,
                       const std::unordered_map<std::string, std::pair<state_id, int>>& states,
                       const std::vector<std::string>& state_names,
                       std::unordered_map<std::uint64_t, transition_seen>& seen,
                       bool& cost_reported) {
    if (!item.IsSequence() || item.size() < 3 || item.size() > 4) {
      report(at(item, fmt::format("a transition is [source, event, target] or [source, event, "
                                  "target, cost]; got {}",
                                  item.IsSequence() ? fmt::format("a list of {}", item.size())
                                                    : describe(item))));
      return;
    }
    auto state = [&](const YAML::Node& n) -> std::optional<state_id> {
      auto s = name(n, "a state");
      if (!s) return std::nullopt;
      if (auto it = states.find(*s); it != states.end()) return it->second.first;
      if (!states_known_ || rejected_states_.count(*s)) return std::nullopt;
      report(at(n, fmt::format("unknown state {} in {}{}", quote_for_message(*s), label,
                               did_you_mean(*s, state_names))));
      return std::nullopt;
    };
    auto from = state(item[0]);
    auto e = event(item[1], events);
    auto to = state(item[2]);
    std::optional<double> c;
    if (item.size() == 4) {
      if (components_ > 1) {
        if (!cost_reported) {
          report(at(item[3], fmt::format("cost on a transition of {} in a model of {} automata: "
                                         "event costs of a composed plant belong to composed "
                                         "states, so give them in the top-level 'costs:' list "
                                         "or in a --costs CSV",
                                         label, components_)));
        }
        cost_reported = true;
        return;
      }
      c = cost(item[3]);
      if (!c) return;
      component_costs_ = true;
    }
    if (!from || !e || !to) return;
    const std::uint64_t key = (std::uint64_t{*from} << 32) | *e;
    const int line = item.Mark().line + 1;
    if (auto it = seen.find(key); it != seen.end()) {
      const transition_seen& prev = it->second;
      if (prev.to != *to) {
        report(at(item, fmt::format("nondeterministic: state '{}' has two transitions on event "
                                    "'{}' (to '{}' at line {} and to '{}')",
                                    state_names[*from], events.name(*e), state_names[prev.to],
                                    prev.line, state_names[*to])));
      } else if (prev.cost != c) {
        report(at(item,
                  fmt::format("transition [{}, {}, {}] is listed twice with different "
                              "costs (first at line {})",
                              state_names[*from], events.name(*e), state_names[*to], prev.line)));
      }
      return;
    }
    seen.emplace(key, transition_seen{*to, line, c});
    b.add_transition(*from, *e, *to, c);
  }

  void read_chi_overrides(const field& f, std::vector<chi_override>& out) {
    const YAML::Node* node = list(f, "chi overrides ({state: \"dead|*\", chi: -1})");
    if (!node) return;
    for (const auto& item : *node) {
      if (!item.IsMap()) {
        report(at(item, fmt::format("expected a chi override {{state: \"dead|*\", chi: -1}}, "
                                    "got {}",
                                    describe(item))));
        continue;
      }
      fields f = keys(item, {"state", "chi"}, "a chi override");
      const field* sf = f.get("state");
      const field* cf = f.get("chi");
      if (!sf || !cf) {
        report(at(item, "a chi override needs both 'state' and 'chi'"));
        continue;
      }
      auto pattern = name(*sf, "a state pattern");
      auto value = pattern ? chi(cf->value, "pattern '" + *pattern + "'") : std::nullopt;
      if (!pattern || !value) continue;
      out.push_back(chi_override{*pattern, *value, at(item, "")});
    }
  }

  void read_costs(const field& f, const event_table& events, std::vector<cost_entry>& out) {
    const YAML::Node* node = list(f, "costs ([state, event, cost])");
    if (!node) return;
    for (const auto& item : *node) {
      YAML::Node s, e, c;
      if (item.IsSequence() && item.size() == 3) {
        s = item[0];
        e = item[1];
        c = item[2];
      } else if (item.IsMap()) {
        fields f = keys(item, {"state", "event", "cost"}, "a cost entry");
        const field* sf = f.get("state");
        const field* ef = f.get("event");
        const field* cf = f.get("cost");
        if (!sf || !ef || !cf) {
          report(at(item, "a cost entry needs 'state', 'event' and 'cost'"));
          continue;
        }
        s = sf->value;
        e = ef->value;
        c = cf->value;
      } else {
        report(at(item, fmt::format("a cost entry is [state, event, cost]; got {}",
                                    item.IsSequence() ? fmt::format("a list of {}", item.size())
                                                      : describe(item))));
        continue;
      }
      auto state = name(s, "a state");
      auto ev = event(e, events);
      auto value = cost(c);
      if (!state || !ev || !value) continue;
      out.push_back(cost_entry{*state, events.name(*ev), *value, at(item, "")});
    }
  }

  std::string source_;
  std::vector<diagnostic> diagnostics_;
  std::unordered_set<std::string> rejected_states_;  // of the automaton being read
  bool states_known_ = false;
  std::size_t components_ = 0;
  bool component_costs_ = false;
};

}  // namespace

model parse_model_yaml_cpp(const std::string& text, const std::string& source) {
  reader r(source);
  try {
    return r.read(text);
  } catch (const stop_reading&) {
    throw parse_error(r.take_diagnostics());
  }
}

}  // namespace musel
