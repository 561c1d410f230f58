// The musel model format (docs/model-format.md): a pull reader over node events
// (model_events.hpp) from JSON (musel's streaming lexer) or YAML (libyaml), straight into the
// automata's CSR arrays: no document tree, no string per transition.
//
// Keys may come in any order. What the usual order (events before automata, states before
// transitions, transitions grouped by source state) lets the reader resolve at once, it
// resolves at once; what it cannot (an automaton before the events, transitions before the
// states, a source state listed again later), it keeps by interned name and resolves at the
// end, so every order gives the same automaton. Diagnostics are reported in file order.
#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <deque>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <utility>
#include <vector>

#include "io/model_events.hpp"
#include "musel/io/model_file.hpp"

namespace musel {

namespace {

using detail::node_event;
using detail::node_kind;
using detail::scalar_style;
using detail::text_pos;

constexpr int format_version = 1;
// Past this many diagnostics the reader stops: the first ones are the useful ones.
constexpr std::size_t max_diagnostics = 20;
// Marks a provisional event id: an event named before the `events:` list was read.
constexpr event_id deferred_event = event_id{1} << 31;
constexpr event_id no_event = std::numeric_limits<event_id>::max();
// Stands for the automaton's label ("automaton 'g'") in messages reported before its name
// is known; replaced when the automaton's map ends.
constexpr std::string_view label_mark = "\x01label\x01";

struct stop_reading {};  // unwinds to the entry point, which throws the collected diagnostics

bool same_cost(double a, double b) {
  return (std::isnan(a) && std::isnan(b)) || a == b;
}

// State names to ids: open addressing over the ids (4 bytes a slot), hashed by name. While
// every state k is named "k" (how unnamed automata are written) there is no table at all.
class name_index {
 public:
  explicit name_index(const std::vector<std::string>& names) : names_(names) {}
  state_id find(std::string_view name) const {
    if (index_named_) {
      if (name.empty() || name.size() > 9 || (name[0] == '0' && name.size() > 1)) return no_state;
      std::uint32_t k = 0;
      for (char c : name) {
        if (c < '0' || c > '9') return no_state;
        k = 10 * k + static_cast<std::uint32_t>(c - '0');
      }
      return k < count_ ? k : no_state;
    }
    const std::size_t mask = slots_.size() - 1;
    for (std::size_t i = std::hash<std::string_view>{}(name)&mask;; i = (i + 1) & mask) {
      const std::uint32_t v = slots_[i];
      if (v == 0) return no_state;
      if (names_[v - 1] == name) return v - 1;
    }
  }
  // Adds names_[id], id being the next one.
  void insert(state_id id) {
    if (index_named_) {
      char digits[16];
      const auto r = std::to_chars(digits, digits + sizeof digits, id);
      if (names_[id] == std::string_view(digits, static_cast<std::size_t>(r.ptr - digits))) {
        ++count_;
        return;
      }
      index_named_ = false;
      for (state_id k = 0; k < count_; ++k) {
        if (2 * (k + 1) > slots_.size()) grow();
        place(k);
      }
    }
    if (2 * (count_ + 1) > slots_.size()) grow();
    place(id);
    ++count_;
  }
  void clear() {
    std::vector<std::uint32_t>().swap(slots_);
    count_ = 0;
    index_named_ = true;
  }

 private:
  void place(state_id id) {
    const std::size_t mask = slots_.size() - 1;
    std::size_t i = std::hash<std::string_view>{}(names_[id]) & mask;
    while (slots_[i] != 0) i = (i + 1) & mask;
    slots_[i] = id + 1;
  }
  void grow() {
    std::vector<std::uint32_t> old = std::move(slots_);
    slots_.assign(std::max<std::size_t>(64, old.size() * 2), 0);
    for (std::uint32_t v : old)
      if (v != 0) place(v - 1);
  }
  const std::vector<std::string>& names_;
  std::vector<std::uint32_t> slots_;
  std::size_t count_ = 0;
  bool index_named_ = true;  // every state k so far is named "k"
};

struct pending_transition {
  state_id from;
  event_id event;
  state_id to;
  int line, column;
  double cost;  // NaN: none
};

// One automaton while it is read.
struct draft {
  std::string name;
  text_pos pos;
  std::size_t first_diagnostic = 0;
  bool failed = false;  // some diagnostic belongs to it: it is not built
  std::vector<std::string> names;
  name_index index{names};
  std::vector<unsigned char> declared;  // names met in transitions before the states list: 0
  std::vector<double> chi;
  std::vector<signed char> marked;  // -1: default (χ ≠ 0)
  std::size_t declared_count = 0;
  std::vector<state_id> order;  // declaration order, when some names came first in transitions
  bool states_given = false, states_done = false;
  std::unordered_set<std::string> rejected;
  std::optional<std::string> initial;
  text_pos initial_pos;
  state_id initial_state = no_state;
  std::vector<int> lines;  // of each state's declaration
  std::vector<event_id> alphabet;
  std::vector<std::pair<state_id, text_pos>> early_uses;  // names used before the states list
  // Transitions: rows of a source state appended in order into CSR arrays while sources
  // ascend, a list of pending transitions otherwise (and while ids are provisional).
  bool csr_mode = true;
  std::vector<pending_transition> row;
  state_id row_from = no_state;
  std::vector<std::uint64_t> counts;
  std::vector<transition> transitions;
  std::vector<double> costs;
  std::vector<std::uint32_t> transition_lines;
  std::vector<pending_transition> pending;
  bool any_cost = false;
  std::optional<text_pos> first_cost;
  std::vector<std::pair<std::string, text_pos>> bar_names;  // names with '|', for > 1 automata
  bool deferred_events = false;
  std::optional<automaton> built;
};

// A transition list element, captured so that the list's length is checked before them.
struct slot {
  node_kind kind = node_kind::end;
  scalar_style style = scalar_style::plain;
  bool null = false;
  text_pos pos;
  std::string text, tag;
};

class reader {
 public:
  reader(detail::event_source& events, std::string source)
      : src_(events), source_(std::move(source)) {}

  model read() {
    m_.source = source_;
    m_.events = std::make_shared<event_table>();
    advance();
    if (ev_.kind == node_kind::end) {
      fail(at(text_pos{1, 1},
              "empty model: expected a map with the keys musel, name, events and automata"));
    }
    if (ev_.kind != node_kind::map) {
      fail(at(ev_.pos, fmt::format("a model file is a map with the keys musel, name, events and "
                                   "automata; got {}",
                                   describe())));
    }
    const text_pos doc = ev_.pos;
    std::optional<text_pos> costs_key;
    for_each_key({"musel", "name", "events", "automata", "chi", "costs"}, "",
                 [&](std::string_view key, text_pos key_pos) {
                   if (key == "musel") {
                     read_version(key_pos);
                   } else if (key == "name") {
                     if (auto n = name_value(key, key_pos, "the model name")) m_.name = *n;
                     skip();
                   } else if (key == "events") {
                     read_events(key, key_pos);
                   } else if (key == "automata") {
                     read_automata(key, key_pos);
                   } else if (key == "chi") {
                     read_chi_overrides(key, key_pos);
                   } else {
                     costs_key = key_pos;
                     read_costs(key, key_pos);
                   }
                 });

    if (!version_seen_) {
      diagnostics_.clear();
      fail(at(doc, "missing format version: the file must start with 'musel: 1'"));
    }
    if (!events_seen_) {
      report(at(doc, "missing key 'events' (the list of events, e.g. - {name: a})"));
      events_done_ = true;
    }
    resolve_deferred_events();
    for (draft& d : drafts_) build(d);
    if (!automata_seen_)
      report(at(doc, "missing key 'automata' (the list of automata of the plant)"));
    for (std::size_t i = 0; i < raw_costs_.size(); ++i) {
      if (!m_.events->find(raw_costs_[i].event)) {
        unknown_event(raw_costs_[i].event, cost_event_pos_[i]);
        continue;
      }
      m_.costs.push_back(std::move(raw_costs_[i]));
    }
    if (costs_key && component_costs_ && drafts_.size() == 1) {
      report(at(*costs_key,
                "costs are given both on transitions and in the top-level 'costs:' list; "
                "give them in one place"));
    }
    if (!diagnostics_.empty()) throw stop_reading{};
    for (draft& d : drafts_) m_.components.push_back(std::move(*d.built));
    return std::move(m_);
  }

  std::vector<diagnostic> take_diagnostics() {
    if (!drafts_.empty()) fix_labels(drafts_.back());
    // File order; "too many errors" stays last.
    const bool capped = !diagnostics_.empty() && diagnostics_.back().line == 0 &&
                        diagnostics_.back().message == "too many errors; stopping here";
    auto end = capped ? diagnostics_.end() - 1 : diagnostics_.end();
    std::stable_sort(diagnostics_.begin(), end, [](const diagnostic& a, const diagnostic& b) {
      return a.line != b.line ? a.line < b.line : a.column < b.column;
    });
    return std::move(diagnostics_);
  }

 private:
  // Events -----------------------------------------------------------------------------------

  void advance() { src_.next(ev_); }

  // Consumes the node at ev_ (a scalar, or a whole map or list).
  void skip() {
    if (ev_.kind == node_kind::map || ev_.kind == node_kind::seq) {
      std::size_t depth = 0;
      do {
        if (ev_.kind == node_kind::map || ev_.kind == node_kind::seq) ++depth;
        if (ev_.kind == node_kind::map_end || ev_.kind == node_kind::seq_end) --depth;
        if (ev_.kind == node_kind::end) return;
        advance();
      } while (depth > 0);
      return;
    }
    if (ev_.kind != node_kind::end) advance();
  }

  std::string describe() const { return describe(ev_.kind, ev_.null, ev_.text); }
  static std::string describe(node_kind kind, bool null, std::string_view text) {
    if (kind == node_kind::map) return "a map";
    if (kind == node_kind::seq) return "a list";
    if (kind != node_kind::scalar || null) return "nothing";
    return quote_for_message(text);
  }

  // Walks the map at ev_: unknown keys (with a hint) and repeated ones are errors; `handle`
  // gets each allowed key with ev_ at its value, and consumes the value.
  template <class F>
  void for_each_key(std::initializer_list<std::string_view> allowed, std::string_view what,
                    F&& handle) {
    advance();
    std::vector<std::pair<std::string_view, int>> seen;  // views of `allowed`
    while (ev_.kind != node_kind::map_end && ev_.kind != node_kind::end) {
      if (ev_.kind != node_kind::scalar || ev_.null) {
        report(at(ev_.pos, fmt::format("a key must be a name, got {}", describe())));
        skip();
        skip();
        continue;
      }
      const text_pos key_pos = ev_.pos;
      const auto known = std::find(allowed.begin(), allowed.end(), ev_.text);
      if (known == allowed.end()) {
        std::vector<std::string> names(allowed.begin(), allowed.end());
        const std::string key(ev_.text);
        std::string hint = did_you_mean(key, names);
        if (hint.empty()) hint = fmt::format(" (expected one of: {})", join(names));
        report(at(key_pos, fmt::format("unknown key {}{}{}", quote_for_message(key),
                                       what.empty() ? "" : fmt::format(" in {}", what), hint)));
        advance();
        skip();
        continue;
      }
      const std::string_view key = *known;
      advance();
      auto first = std::find_if(seen.begin(), seen.end(), [&](auto& p) { return p.first == key; });
      if (first != seen.end()) {
        report(at(key_pos,
                  fmt::format("duplicate key '{}' (first given at line {})", key, first->second)));
        skip();
        continue;
      }
      seen.emplace_back(key, key_pos.line);
      handle(key, key_pos);
    }
    advance();
  }

  static std::string join(const std::vector<std::string>& v) {
    std::string out;
    for (const auto& s : v) out += (out.empty() ? "" : ", ") + s;
    return out;
  }

  // Diagnostics ------------------------------------------------------------------------------

  diagnostic at(text_pos pos, std::string message) const {
    if (pos.line == 0) pos = {1, 1};
    return diagnostic{source_, pos.line, pos.column, std::move(message)};
  }

  void report(diagnostic d) {
    if (current_) current_->failed = true;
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

  std::string label(const draft& d) const {
    if (!d.name.empty()) return "automaton '" + d.name + "'";
    return std::string(label_mark);
  }
  void fix_labels(draft& d) {
    const std::string l = d.name.empty() ? "the automaton" : "automaton '" + d.name + "'";
    for (std::size_t i = d.first_diagnostic; i < diagnostics_.size(); ++i) {
      std::string& s = diagnostics_[i].message;
      for (std::size_t p; (p = s.find(label_mark)) != std::string::npos;)
        s.replace(p, label_mark.size(), l);
    }
  }

  // Scalars ----------------------------------------------------------------------------------

  // The name at ev_ (not consumed): a non-empty scalar.
  std::optional<std::string_view> name_here(std::string_view what) {
    if (ev_.kind != node_kind::scalar || ev_.null) {
      report(at(ev_.pos, fmt::format("expected {} (a name), got {}", what, describe())));
      return std::nullopt;
    }
    if (ev_.text.empty()) {
      report(at(ev_.pos, fmt::format("{} must not be empty", what)));
      return std::nullopt;
    }
    return ev_.text;
  }
  // The same for the value of `key:` (a missing value is located at the key).
  std::optional<std::string_view> name_value(std::string_view key, text_pos key_pos,
                                             std::string_view what) {
    if (ev_.kind == node_kind::scalar && ev_.null && ev_.style == scalar_style::plain) {
      report(at(key_pos, fmt::format("expected {} (a name) after '{}:'", what, key)));
      return std::nullopt;
    }
    return name_here(what);
  }

  // A finite number. Quoted scalars are strings, not numbers (as in JSON).
  std::optional<double> number(node_kind kind, scalar_style style, bool null, std::string_view tag,
                               std::string_view text, text_pos pos, std::string_view what) {
    const bool numeric_tag = style == scalar_style::plain ||
                             (style == scalar_style::tagged &&
                              (tag == "tag:yaml.org,2002:float" || tag == "tag:yaml.org,2002:int"));
    if (kind != node_kind::scalar || !numeric_tag || (null && style == scalar_style::plain)) {
      const bool scalar = kind == node_kind::scalar && !(null && style == scalar_style::plain);
      report(at(pos, fmt::format("expected a number for {}, got {}{}", what,
                                 scalar ? "the string " : "", describe(kind, null, text))));
      return std::nullopt;
    }
    bool special = false;
    const bool letters = text.find_first_of("nNiI") != std::string_view::npos;
    for (std::size_t i = 0; letters && i + 2 < text.size() && !special; ++i) {
      auto lc = [&](std::size_t k) {
        return static_cast<char>(std::tolower(static_cast<unsigned char>(text[k])));
      };
      special = (lc(i) == 'n' && lc(i + 1) == 'a' && lc(i + 2) == 'n') ||
                (lc(i) == 'i' && lc(i + 1) == 'n' && lc(i + 2) == 'f');
    }
    if (special) {
      report(at(pos,
                fmt::format("{} must be a finite number, got {}", what, quote_for_message(text))));
      return std::nullopt;
    }
    std::string_view digits = text;
    if (!digits.empty() && digits.front() == '+') digits.remove_prefix(1);
    double value = 0.0;
    auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
    if (ec == std::errc::result_out_of_range) {
      report(
          at(pos, fmt::format("number {} for {} is out of range", quote_for_message(text), what)));
      return std::nullopt;
    }
    if (digits.empty() || ec != std::errc{} || ptr != digits.data() + digits.size() ||
        (digits.size() < text.size() && digits.front() == '-')) {
      report(
          at(pos, fmt::format("expected a number for {}, got {}", what, quote_for_message(text))));
      return std::nullopt;
    }
    return value;
  }
  std::optional<double> number_here(std::string_view what) {
    return number(ev_.kind, ev_.style, ev_.null, ev_.tag, ev_.text, ev_.pos, what);
  }

  std::optional<bool> boolean_here(std::string_view what) {
    if (ev_.kind == node_kind::scalar &&
        (ev_.style == scalar_style::plain ||
         (ev_.style == scalar_style::tagged && ev_.tag == "tag:yaml.org,2002:bool"))) {
      const std::string_view s = ev_.text;
      if (s == "true" || s == "True" || s == "TRUE") return true;
      if (s == "false" || s == "False" || s == "FALSE") return false;
    }
    report(at(ev_.pos, fmt::format("expected true or false for {}, got {}", what, describe())));
    return std::nullopt;
  }

  // A χ value in [−1, 1].
  std::optional<double> chi_here(const std::string& of) {
    auto v = number_here("chi");
    if (v && !(*v >= -1.0 && *v <= 1.0)) {
      report(at(ev_.pos, fmt::format("chi {} of {} is outside [-1, 1]", ev_.text, of)));
      return std::nullopt;
    }
    return v;
  }

  // An event cost in [0, 1).
  std::optional<double> cost(node_kind kind, scalar_style style, bool null, std::string_view tag,
                             std::string_view text, text_pos pos) {
    auto v = number(kind, style, null, tag, text, pos, "the cost");
    if (!v) return v;
    if (*v < 0.0) {
      report(at(pos, fmt::format("cost {} is negative (event costs are in [0, 1))", text)));
      return std::nullopt;
    }
    if (*v >= 1.0) {
      report(at(pos, fmt::format("cost {} is not below 1 (event costs are in [0, 1))", text)));
      return std::nullopt;
    }
    return v;
  }

  // Checks that ev_ (the value of `key:`) is a list; reports and consumes it otherwise.
  bool list_value(std::string_view key, text_pos key_pos, std::string_view what) {
    if (ev_.kind == node_kind::seq) return true;
    const bool empty = ev_.kind == node_kind::scalar && ev_.null;
    report(at(empty ? key_pos : ev_.pos,
              fmt::format("expected a list of {} after '{}:', got {}", what, key, describe())));
    skip();
    return false;
  }

  void unknown_event(const std::string& e, text_pos pos) {
    std::string hint = did_you_mean(e, m_.events->names());
    if (hint.empty()) hint = " (events are declared in the top-level 'events:' list)";
    report(at(pos, fmt::format("unknown event {}{}", quote_for_message(e), hint)));
  }

  // The event named `e` at `pos`: its id, a provisional id before the events are read, or
  // nothing (reported) when unknown.
  std::optional<event_id> event_named(std::string_view e, text_pos pos) {
    if (events_done_) {
      if (auto id = m_.events->find(e)) return id;
      unknown_event(std::string(e), pos);
      return std::nullopt;
    }
    auto [it, added] =
        early_event_index_.try_emplace(std::string(e), static_cast<event_id>(early_events_.size()));
    if (added) early_events_.push_back(it->first);
    early_event_uses_.emplace_back(it->second, pos);
    if (current_) current_->deferred_events = true;
    return it->second | deferred_event;
  }

  // Parts ------------------------------------------------------------------------------------

  void read_version(text_pos key_pos) {
    version_seen_ = true;
    int version = 0;
    bool ok = ev_.kind == node_kind::scalar && ev_.style == scalar_style::plain && !ev_.null;
    if (ok) {
      auto [ptr, ec] = std::from_chars(ev_.text.data(), ev_.text.data() + ev_.text.size(), version);
      ok = ec == std::errc{} && ptr == ev_.text.data() + ev_.text.size();
    }
    if (!ok) {
      const bool empty = ev_.kind == node_kind::scalar && ev_.null;
      fail(at(empty ? key_pos : ev_.pos,
              fmt::format("the format version 'musel:' must be the number {}, got {}",
                          format_version, describe())));
    }
    if (version != format_version) {
      fail(at(ev_.pos, fmt::format("unsupported model format version {} (this musel reads "
                                   "version {})",
                                   version, format_version)));
    }
    skip();
  }

  void read_events(std::string_view key, text_pos key_pos) {
    events_seen_ = true;
    events_done_ = true;  // even when the list is wrong: uses are then checked against it
    if (!list_value(key, key_pos, "events")) return;
    event_table& table = *m_.events;
    advance();
    while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end) {
      const text_pos item = ev_.pos;
      std::optional<std::string> n;
      bool controllable = false;
      if (ev_.kind == node_kind::map) {
        bool has_name = false;
        for_each_key({"name", "controllable"}, "an event", [&](std::string_view k, text_pos kp) {
          if (k == "name") {
            has_name = true;
            if (auto v = name_value(k, kp, "an event name")) n = std::string(*v);
          } else if (auto c = boolean_here("'controllable'")) {
            controllable = *c;
          }
          skip();
        });
        if (!has_name) report(at(item, "an event needs a 'name'"));
      } else if (ev_.kind == node_kind::scalar) {
        if (auto v = name_here("an event name")) n = std::string(*v);
        skip();
      } else {
        report(at(item, fmt::format("expected an event ({{name: a, controllable: true}} or a "
                                    "name), got {}",
                                    describe())));
        skip();
      }
      if (!n) continue;
      if (auto id = table.find(*n)) {
        report(at(item, fmt::format("duplicate event '{}' (first declared at line {})", *n,
                                    event_lines_[*id])));
        continue;
      }
      table.add(*n, controllable);
      event_lines_.push_back(item.line);
    }
    advance();
  }

  void read_automata(std::string_view /*key*/, text_pos key_pos) {
    automata_seen_ = true;
    if (ev_.kind != node_kind::seq) {
      const bool empty = ev_.kind == node_kind::scalar && ev_.null;
      fail(at(empty ? key_pos : ev_.pos,
              fmt::format("expected a list of automata, got {}", describe())));
    }
    const text_pos list_pos = ev_.pos;
    advance();
    if (ev_.kind == node_kind::seq_end)
      fail(at(list_pos, "the model has no automata: 'automata' needs at least one"));
    std::vector<std::pair<std::string, int>> names;
    while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end) {
      drafts_.emplace_back();
      draft& d = drafts_.back();
      d.pos = ev_.pos;
      d.first_diagnostic = diagnostics_.size();
      current_ = &d;
      read_automaton(d);
      fix_labels(d);
      if (!d.name.empty()) {
        auto it = std::find_if(names.begin(), names.end(),
                               [&](const auto& p) { return p.first == d.name; });
        if (it != names.end())
          report(at(d.pos, fmt::format("duplicate automaton name '{}' (first used at line {})",
                                       d.name, it->second)));
        names.emplace_back(d.name, d.pos.line);
      }
      current_ = nullptr;
    }
    advance();
    if (drafts_.size() > 1) {
      for (draft& d : drafts_) {
        current_ = &d;
        for (const auto& [n, pos] : d.bar_names) {
          report(at(pos, fmt::format("state name {} contains '|', which joins component state "
                                     "names in a composed plant",
                                     quote_for_message(n))));
        }
        if (d.first_cost) {
          report(at(*d.first_cost,
                    fmt::format("cost on a transition of {} in a model of {} automata: event "
                                "costs of a composed plant belong to composed states, so give "
                                "them in the top-level 'costs:' list or in a --costs CSV",
                                d.name.empty() ? std::string("the automaton")
                                               : "automaton '" + d.name + "'",
                                drafts_.size())));
        }
        current_ = nullptr;
      }
    } else if (drafts_.size() == 1 && drafts_.front().any_cost) {
      component_costs_ = true;
    }
  }

  void read_automaton(draft& d) {
    if (ev_.kind != node_kind::map) {
      report(at(ev_.pos, fmt::format("expected an automaton (a map with name, initial, states, "
                                     "transitions), got {}",
                                     describe())));
      skip();
      return;
    }
    for_each_key({"name", "initial", "states", "alphabet", "transitions"}, "an automaton",
                 [&](std::string_view key, text_pos key_pos) {
                   if (key == "name") {
                     if (auto n = name_value(key, key_pos, "the automaton name"))
                       d.name = std::string(*n);
                     skip();
                   } else if (key == "initial") {
                     if (auto n = name_value(key, key_pos, "the initial state")) {
                       d.initial = std::string(*n);
                       d.initial_pos = ev_.pos;
                     }
                     skip();
                   } else if (key == "states") {
                     d.states_given = true;
                     if (list_value(key, key_pos, "states")) {
                       advance();
                       while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end)
                         read_state(d);
                       advance();
                       d.states_done = true;
                     }
                   } else if (key == "alphabet") {
                     if (list_value(key, key_pos, "event names")) {
                       advance();
                       while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end) {
                         if (auto e = name_here("an event"))
                           if (auto id = event_named(*e, ev_.pos)) d.alphabet.push_back(*id);
                         skip();
                       }
                       advance();
                     }
                   } else {
                     if (list_value(key, key_pos, "transitions")) {
                       advance();
                       while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end)
                         read_transition(d);
                       advance();
                     }
                   }
                 });
    finish_automaton(d);
  }

  // Adds or declares state `n`; its id.
  state_id declare(draft& d, std::string_view n, double chi, signed char marked) {
    state_id s = d.index.find(n);
    if (s == no_state) {
      s = static_cast<state_id>(d.names.size());
      d.names.emplace_back(n);
      d.chi.push_back(chi);
      d.marked.push_back(marked);
      d.declared.push_back(1);
      d.index.insert(s);
    } else {
      d.chi[s] = chi;
      d.marked[s] = marked;
      d.declared[s] = 1;
    }
    if (!d.order.empty() || s != d.declared_count) {
      if (d.order.empty())
        for (state_id k = 0; k < d.declared_count; ++k) d.order.push_back(k);
      d.order.push_back(s);
    }
    ++d.declared_count;
    return s;
  }

  void read_state(draft& d) {
    const text_pos item = ev_.pos;
    std::optional<std::string> n;
    std::optional<double> value;
    std::optional<bool> marked;
    bool ok = true;
    if (ev_.kind == node_kind::map) {
      bool has_name = false;
      for_each_key({"name", "chi", "marked"}, "a state", [&](std::string_view k, text_pos kp) {
        if (k == "name") {
          has_name = true;
          if (auto v = name_value(k, kp, "a state name")) n = std::string(*v);
        } else if (k == "chi") {
          value = chi_here(n ? "state '" + *n + "'" : std::string("a state"));
          ok = ok && value.has_value();
        } else {
          marked = boolean_here("'marked'");
          ok = ok && marked.has_value();
        }
        skip();
      });
      if (!has_name) report(at(item, "a state needs a 'name'"));
    } else if (ev_.kind == node_kind::scalar) {
      auto v = name_here("a state name");
      if (!v) {
        skip();
        return;
      }
      // The common case, a bare name: no copy.
      add_state(d, *v, item, 0.0, -1);
      skip();
      return;
    } else {
      report(at(item, fmt::format("expected a state ({{name: idle, chi: 0.2}} or a name), got {}",
                                  describe())));
      skip();
      return;
    }
    if (!n) return;
    if (!ok) {
      d.rejected.insert(*n);  // known, so that uses of it do not pile up more errors
      return;
    }
    add_state(d, *n, item, value.value_or(0.0), marked ? (*marked ? 1 : 0) : -1);
  }

  void add_state(draft& d, std::string_view n, text_pos item, double chi, signed char marked) {
    if (const state_id s = d.index.find(n); s != no_state && d.declared[s]) {
      report(at(item, fmt::format("duplicate state '{}' in {} (first declared at line {})", n,
                                  label(d), d.lines[s])));
      return;
    }
    if (n.find('|') != std::string_view::npos && d.bar_names.size() <= max_diagnostics)
      d.bar_names.emplace_back(std::string(n), item);
    const state_id s = declare(d, n, chi, marked);
    if (d.lines.size() <= s) d.lines.resize(s + 1);
    d.lines[s] = item.line;
  }

  // The state named by slot `x`: its id, a provisional one before the states list, or nothing.
  std::optional<state_id> state_named(draft& d, const slot& x) {
    if (x.kind != node_kind::scalar || x.null) {
      report(at(x.pos, fmt::format("expected a state (a name), got {}",
                                   describe(x.kind, x.null, x.text))));
      return std::nullopt;
    }
    if (x.text.empty()) {
      report(at(x.pos, "a state must not be empty"));
      return std::nullopt;
    }
    const state_id s = d.index.find(x.text);
    if (s != no_state && (d.declared[s] || !d.states_done)) return s;
    if (d.states_given && !d.states_done) return std::nullopt;  // a wrong 'states:' (reported)
    if (d.states_done) {
      if (s == no_state && !d.rejected.count(x.text)) {
        report(at(x.pos, fmt::format("unknown state {} in {}{}", quote_for_message(x.text),
                                     label(d), did_you_mean(x.text, d.names))));
      }
      return std::nullopt;
    }
    // Before the states list: interned now, checked when the list has been read.
    const state_id id = static_cast<state_id>(d.names.size());
    d.names.push_back(x.text);
    d.chi.push_back(0.0);
    d.marked.push_back(-1);
    d.declared.push_back(0);
    d.index.insert(id);
    d.early_uses.emplace_back(id, x.pos);
    return id;
  }

  void read_transition(draft& d) {
    const text_pos item = ev_.pos;
    if (ev_.kind != node_kind::seq) {
      report(at(item, fmt::format("a transition is [source, event, target] or [source, event, "
                                  "target, cost]; got {}",
                                  describe())));
      skip();
      return;
    }
    advance();
    std::size_t count = 0;
    while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end) {
      if (count < 4) {
        slot& x = slots_[count];
        x.kind = ev_.kind;
        x.style = ev_.style;
        x.null = ev_.null;
        x.pos = ev_.pos;
        if (ev_.kind == node_kind::scalar) {
          x.text.assign(ev_.text);
          x.tag.assign(ev_.tag);
        } else {
          x.text.clear();
        }
      }
      ++count;
      skip();
    }
    advance();
    if (count < 3 || count > 4) {
      report(at(item, fmt::format("a transition is [source, event, target] or [source, event, "
                                  "target, cost]; got a list of {}",
                                  count)));
      return;
    }
    // A list starting with a state before the states list was given, or in an automaton
    // without one: uses are then not checked (its absence is reported).
    auto from = state_named(d, slots_[0]);
    std::optional<event_id> e;
    if (auto n = slot_name(slots_[1], "an event")) e = event_named(*n, slots_[1].pos);
    auto to = state_named(d, slots_[2]);
    double c = std::numeric_limits<double>::quiet_NaN();
    if (count == 4) {
      const slot& x = slots_[3];
      if (!d.first_cost) d.first_cost = x.pos;
      auto v = cost(x.kind, x.style, x.null, x.tag, x.text, x.pos);
      if (!v) return;
      c = *v;
      d.any_cost = true;
    }
    if (!from || !e || !to) return;
    add_transition(d, {*from, *e, *to, item.line, item.column, c});
  }

  std::optional<std::string_view> slot_name(const slot& x, std::string_view what) {
    if (x.kind != node_kind::scalar || x.null) {
      report(at(x.pos, fmt::format("expected {} (a name), got {}", what,
                                   describe(x.kind, x.null, x.text))));
      return std::nullopt;
    }
    if (x.text.empty()) {
      report(at(x.pos, fmt::format("{} must not be empty", what)));
      return std::nullopt;
    }
    return x.text;
  }

  // Transitions ------------------------------------------------------------------------------

  void add_transition(draft& d, const pending_transition& t) {
    if (!d.csr_mode || !d.states_done || (t.event & deferred_event)) {
      if (d.csr_mode) to_pending(d);
      d.pending.push_back(t);
      return;
    }
    if (t.from == d.row_from) {
      d.row.push_back(t);
      return;
    }
    if (d.row_from == no_state || t.from > d.row_from) {
      flush_row(d);
      d.row_from = t.from;
      d.row.push_back(t);
      return;
    }
    to_pending(d);
    d.pending.push_back(t);
  }

  // Checks a group of transitions of one state on one event (in file order): the first is
  // kept, the others must repeat it.
  void check_repeats(draft& d, const pending_transition& first, std::uint32_t first_line,
                     const pending_transition& t) {
    const event_id ev = t.event;
    if (first.to != t.to) {
      report(at({t.line, t.column},
                fmt::format("nondeterministic: state '{}' has two transitions on event '{}' (to "
                            "'{}' at line {} and to '{}')",
                            d.names[t.from], m_.events->name(ev), d.names[first.to], first_line,
                            d.names[t.to])));
    } else if (!same_cost(first.cost, t.cost)) {
      report(at({t.line, t.column},
                fmt::format("transition [{}, {}, {}] is listed twice with different costs "
                            "(first at line {})",
                            d.names[t.from], m_.events->name(ev), d.names[t.to], first_line)));
    }
  }

  void flush_row(draft& d) {
    if (d.row_from == no_state) return;
    auto& r = d.row;
    auto by_event = [](const pending_transition& a, const pending_transition& b) {
      return a.event < b.event;
    };
    if (!std::is_sorted(r.begin(), r.end(), by_event))
      std::stable_sort(r.begin(), r.end(), by_event);
    if (d.counts.empty()) d.counts.assign(d.names.size(), 0);
    std::uint64_t kept = 0;
    std::size_t first = 0;
    for (std::size_t i = 0; i < r.size(); ++i) {
      if (i > 0 && r[i].event == r[first].event) {
        check_repeats(d, r[first], static_cast<std::uint32_t>(r[first].line), r[i]);
        continue;
      }
      first = i;
      d.transitions.push_back({r[i].event, r[i].to});
      d.costs.push_back(r[i].cost);
      d.transition_lines.push_back(static_cast<std::uint32_t>(r[i].line));
      ++kept;
    }
    d.counts[d.row_from] = kept;
    r.clear();
  }

  // From rows to the pending list: a source state listed again, or provisional ids.
  void to_pending(draft& d) {
    if (!d.csr_mode) return;
    flush_row(d);
    d.csr_mode = false;
    std::size_t k = 0;
    for (state_id s = 0; s < d.counts.size(); ++s) {
      for (std::uint64_t j = 0; j < d.counts[s]; ++j, ++k) {
        d.pending.push_back({s, d.transitions[k].event, d.transitions[k].target,
                             static_cast<int>(d.transition_lines[k]), 0, d.costs[k]});
      }
    }
    std::vector<std::uint64_t>().swap(d.counts);
    std::vector<transition>().swap(d.transitions);
    std::vector<double>().swap(d.costs);
    std::vector<std::uint32_t>().swap(d.transition_lines);
  }

  // The end of an automaton's map: the initial state, uses made before the states list, and
  // the automaton itself when its events are known.
  void finish_automaton(draft& d) {
    if (!d.states_given) report(at(d.pos, fmt::format("{} has no 'states' list", label(d))));
    for (const auto& [s, pos] : d.early_uses) {
      if (!d.declared[s] && d.states_done && !d.rejected.count(d.names[s])) {
        report(at(pos, fmt::format("unknown state {} in {}{}", quote_for_message(d.names[s]),
                                   label(d), did_you_mean(d.names[s], declared_names(d)))));
      }
    }
    if (d.initial) {
      const state_id s = d.index.find(*d.initial);
      if (s != no_state && d.declared[s]) {
        d.initial_state = s;
      } else if (d.states_done && !d.rejected.count(*d.initial)) {
        report(at(d.initial_pos,
                  fmt::format("unknown initial state {} in {}{}", quote_for_message(*d.initial),
                              label(d), did_you_mean(*d.initial, declared_names(d)))));
      }
    } else if (d.declared_count > 0) {
      report(at(d.pos, fmt::format("{} has no initial state (add 'initial: <state>')", label(d))));
    }
    flush_row(d);
    if (events_done_ && !d.deferred_events) build(d);
  }

  static std::vector<std::string> declared_names(const draft& d) {
    std::vector<std::string> out;
    for (state_id s = 0; s < d.names.size(); ++s)
      if (d.declared[s]) out.push_back(d.names[s]);
    return out;
  }

  // Provisional event ids, once the events are known.
  void resolve_deferred_events() {
    if (early_events_.empty()) return;
    std::vector<event_id> real(early_events_.size(), no_event);
    for (std::size_t i = 0; i < early_events_.size(); ++i)
      if (auto id = m_.events->find(early_events_[i])) real[i] = *id;
    for (const auto& [e, pos] : early_event_uses_)
      if (real[e] == no_event) unknown_event(early_events_[e], pos);
    for (draft& d : drafts_) {
      if (!d.deferred_events) continue;
      current_ = &d;
      auto fix = [&](event_id e) { return (e & deferred_event) ? real[e & ~deferred_event] : e; };
      std::vector<event_id> alphabet;
      for (event_id e : d.alphabet)
        if (fix(e) != no_event) alphabet.push_back(fix(e));
      d.alphabet = std::move(alphabet);
      std::vector<pending_transition> kept;
      for (pending_transition t : d.pending) {
        t.event = fix(t.event);
        if (t.event != no_event) kept.push_back(t);
      }
      d.pending = std::move(kept);
      d.deferred_events = false;
      current_ = nullptr;
    }
  }

  void build(draft& d) {
    if (d.built || d.failed) return;
    current_ = &d;
    const std::size_t n = d.names.size();
    automaton::parts p;
    if (!d.csr_mode) {
      // Sort by source and event, keeping file order, then check repeats.
      auto& v = d.pending;
      std::stable_sort(v.begin(), v.end(), [](const auto& a, const auto& b) {
        return a.from != b.from ? a.from < b.from : a.event < b.event;
      });
      d.counts.assign(n, 0);
      std::size_t first = 0;
      for (std::size_t i = 0; i < v.size(); ++i) {
        if (i > 0 && v[i].from == v[first].from && v[i].event == v[first].event) {
          check_repeats(d, v[first], static_cast<std::uint32_t>(v[first].line), v[i]);
          continue;
        }
        first = i;
        d.transitions.push_back({v[i].event, v[i].to});
        d.costs.push_back(v[i].cost);
        ++d.counts[v[i].from];
      }
      std::vector<pending_transition>().swap(v);
    }
    std::vector<std::uint32_t>().swap(d.transition_lines);
    if (d.failed) {
      current_ = nullptr;
      return;
    }
    if (d.counts.empty()) d.counts.assign(n, 0);
    p.name = d.name;
    p.events = m_.events;
    p.alphabet.assign(m_.events->size(), 0);
    for (const transition& t : d.transitions) p.alphabet[t.event] = 1;
    for (event_id e : d.alphabet) p.alphabet[e] = 1;
    p.offsets.resize(n + 1);
    p.offsets[0] = 0;
    for (std::size_t s = 0; s < n; ++s) p.offsets[s + 1] = p.offsets[s] + d.counts[s];
    std::vector<std::uint64_t>().swap(d.counts);
    if (d.any_cost) {
      for (double& c : d.costs)
        if (std::isnan(c)) c = 0.0;
      p.costs = std::move(d.costs);
    } else {
      std::vector<double>().swap(d.costs);
    }
    p.transitions = std::move(d.transitions);
    d.index.clear();
    p.marked.resize(n);
    for (std::size_t s = 0; s < n; ++s)
      p.marked[s] = d.marked[s] < 0 ? (d.chi[s] != 0.0) : static_cast<unsigned char>(d.marked[s]);
    std::vector<signed char>().swap(d.marked);
    p.chi = std::move(d.chi);
    p.names = std::move(d.names);
    p.initial = d.initial_state;
    if (!d.order.empty()) renumber(p, d.order);
    try {
      d.built = automaton::from_parts(std::move(p));
    } catch (const model_error& e) {
      report(at(d.pos, e.what()));
    }
    current_ = nullptr;
  }

  // States numbered in the order of the states list (some were first met in transitions).
  static void renumber(automaton::parts& p, const std::vector<state_id>& order) {
    const std::size_t n = order.size();
    std::vector<state_id> id(p.names.size(), no_state);
    for (std::size_t k = 0; k < n; ++k) id[order[k]] = static_cast<state_id>(k);
    automaton::parts q;
    q.name = std::move(p.name);
    q.events = std::move(p.events);
    q.alphabet = std::move(p.alphabet);
    q.offsets.assign(n + 1, 0);
    for (std::size_t k = 0; k < n; ++k) {
      const state_id s = order[k];
      q.offsets[k + 1] = q.offsets[k] + (p.offsets[s + 1] - p.offsets[s]);
      for (std::uint64_t j = p.offsets[s]; j < p.offsets[s + 1]; ++j) {
        q.transitions.push_back({p.transitions[j].event, id[p.transitions[j].target]});
        if (!p.costs.empty()) q.costs.push_back(p.costs[j]);
      }
      q.chi.push_back(p.chi[s]);
      q.marked.push_back(p.marked[s]);
      q.names.push_back(std::move(p.names[s]));
    }
    q.initial = p.initial == no_state ? no_state : id[p.initial];
    p = std::move(q);
  }

  // χ overrides and costs ----------------------------------------------------------------------

  void read_chi_overrides(std::string_view key, text_pos key_pos) {
    if (!list_value(key, key_pos, "chi overrides ({state: \"dead|*\", chi: -1})")) return;
    advance();
    while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end) {
      const text_pos item = ev_.pos;
      if (ev_.kind != node_kind::map) {
        report(at(item, fmt::format("expected a chi override {{state: \"dead|*\", chi: -1}}, "
                                    "got {}",
                                    describe())));
        skip();
        continue;
      }
      std::optional<std::string> pattern;
      std::optional<double> value;
      bool has_state = false, has_chi = false, chi_bad = false;
      std::string chi_text;
      text_pos chi_pos;
      for_each_key({"state", "chi"}, "a chi override", [&](std::string_view k, text_pos kp) {
        if (k == "state") {
          has_state = true;
          if (auto v = name_value(k, kp, "a state pattern")) pattern = std::string(*v);
        } else {
          has_chi = true;
          value = number_here("chi");
          chi_bad = !value;
          chi_text = ev_.text;
          chi_pos = ev_.pos;
        }
        skip();
      });
      if (!has_state || !has_chi) {
        report(at(item, "a chi override needs both 'state' and 'chi'"));
        continue;
      }
      if (!pattern || chi_bad) continue;
      if (!(*value >= -1.0 && *value <= 1.0)) {
        report(at(chi_pos,
                  fmt::format("chi {} of pattern '{}' is outside [-1, 1]", chi_text, *pattern)));
        continue;
      }
      m_.chi_overrides.push_back(chi_override{*pattern, *value, at(item, "")});
    }
    advance();
  }

  void read_costs(std::string_view key, text_pos key_pos) {
    if (!list_value(key, key_pos, "costs ([state, event, cost])")) return;
    advance();
    while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end) {
      const text_pos item = ev_.pos;
      slot s, e, c;
      auto take = [&](slot& x) {
        x.kind = ev_.kind;
        x.style = ev_.style;
        x.null = ev_.null;
        x.pos = ev_.pos;
        x.text.assign(ev_.kind == node_kind::scalar ? ev_.text : std::string_view());
        x.tag.assign(ev_.tag);
        skip();
      };
      if (ev_.kind == node_kind::seq) {
        advance();
        std::size_t count = 0;
        while (ev_.kind != node_kind::seq_end && ev_.kind != node_kind::end) {
          if (count < 3)
            take(count == 0 ? s : count == 1 ? e : c);
          else
            skip();
          ++count;
        }
        advance();
        if (count != 3) {
          report(at(item,
                    fmt::format("a cost entry is [state, event, cost]; got a list of {}", count)));
          continue;
        }
      } else if (ev_.kind == node_kind::map) {
        bool hs = false, he = false, hc = false;
        for_each_key({"state", "event", "cost"}, "a cost entry", [&](std::string_view k, text_pos) {
          if (k == "state") {
            hs = true;
            take(s);
          } else if (k == "event") {
            he = true;
            take(e);
          } else {
            hc = true;
            take(c);
          }
        });
        if (!hs || !he || !hc) {
          report(at(item, "a cost entry needs 'state', 'event' and 'cost'"));
          continue;
        }
      } else {
        report(at(item, fmt::format("a cost entry is [state, event, cost]; got {}", describe())));
        skip();
        continue;
      }
      auto state = slot_name(s, "a state");
      auto ev = slot_name(e, "an event");
      auto value = cost(c.kind, c.style, c.null, c.tag, c.text, c.pos);
      if (!state || !ev || !value) continue;
      raw_costs_.push_back({std::string(*state), std::string(*ev), *value, at(item, "")});
      cost_event_pos_.push_back(e.pos);
    }
    advance();
  }

  detail::event_source& src_;
  std::string source_;
  node_event ev_;
  model m_;
  std::vector<diagnostic> diagnostics_;
  std::deque<draft> drafts_;  // stable addresses: a draft's name index refers to its names
  draft* current_ = nullptr;
  slot slots_[4];
  std::vector<int> event_lines_;  // line of each event's declaration
  bool version_seen_ = false, events_seen_ = false, events_done_ = false;
  bool automata_seen_ = false, component_costs_ = false;
  std::unordered_map<std::string, event_id> early_event_index_;
  std::vector<std::string> early_events_;
  std::vector<std::pair<event_id, text_pos>> early_event_uses_;
  std::vector<cost_entry> raw_costs_;
  std::vector<text_pos> cost_event_pos_;
};

model read_events(detail::event_source& events, const std::string& source) {
  reader r(events, source);
  try {
    return r.read();
  } catch (const stop_reading&) {
    throw parse_error(r.take_diagnostics());
  } catch (const detail::syntax_error& e) {
    // Malformed text makes what was found before it beside the point: it is the one error.
    throw parse_error(diagnostic{source, e.pos.line, e.pos.column, e.message});
  }
}

}  // namespace

model parse_model_yaml(const std::string& text, const std::string& source) {
  detail::byte_input in{std::string_view(text)};
  return read_events(*detail::yaml_events(in), source);
}

model parse_model_json(std::string_view text, const std::string& source) {
  detail::byte_input in{text};
  return read_events(*detail::json_events(in), source);
}

model read_model_text(const std::filesystem::path& file, model_syntax syntax) {
  detail::byte_input in(file, "the model file");
  auto events = syntax == model_syntax::json ? detail::json_events(in) : detail::yaml_events(in);
  return read_events(*events, file.string());
}

}  // namespace musel
