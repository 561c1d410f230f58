#include "musel/automaton/automaton.hpp"

#include <fmt/format.h>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <functional>
#include <numeric>
#include <thread>

#include "musel/error.hpp"
#include "util/parallel.hpp"

namespace musel {

namespace {
// `where` makes the location text, only when the check fails: χ is set once a state by the
// readers and once a state an evaluation by synthesis, and formatting a name each time cost
// more than the check.
template <class Where>
void check_chi(double value, const Where& where) {
  if (!(value >= -1.0 && value <= 1.0)) {
    throw model_error(fmt::format("chi {} of {} is outside [-1, 1]", value, where()));
  }
}
// The CSR arrays from_parts and from_borrowed check, as spans.
struct csr_view {
  std::span<const std::uint64_t> offsets;
  std::span<const transition> transitions;
  std::size_t events = 0;
};

// Whether the rows [lo, hi) have targets and events in range and events strictly increasing;
// marks their events in `seen`.
bool rows_valid(const csr_view& p, std::size_t lo, std::size_t hi, std::size_t n,
                unsigned char* seen) {
  for (std::size_t s = lo; s < hi; ++s) {
    if (p.offsets[s + 1] < p.offsets[s] || p.offsets[s + 1] > p.transitions.size()) return false;
    for (auto i = p.offsets[s]; i < p.offsets[s + 1]; ++i) {
      const transition& t = p.transitions[i];
      if (t.target >= n || t.event >= p.events) return false;
      if (i > p.offsets[s] && p.transitions[i - 1].event >= t.event) return false;
      seen[t.event] = 1;
    }
  }
  return true;
}

// True when p is valid, with its events marked in `alphabet` (then no serial pass is needed);
// false when it is too small to be worth threads or some row is invalid.
bool check_rows_parallel(const csr_view& p, std::size_t n, std::vector<unsigned char>& alphabet) {
  constexpr std::size_t min_transitions = std::size_t{1} << 22;
  const std::size_t threads = std::min<std::size_t>(std::thread::hardware_concurrency(), 8);
  if (threads < 2 || p.transitions.size() < min_transitions) return false;
  const std::vector<std::size_t> bounds = detail::entry_balanced_ranges(p.offsets, threads);
  std::vector<std::vector<unsigned char>> seen(threads, std::vector<unsigned char>(p.events, 0));
  std::vector<unsigned char> ok(threads, 0);
  std::vector<std::function<void()>> tasks;
  for (std::size_t k = 0; k < threads; ++k)
    tasks.emplace_back(
        [&, k] { ok[k] = rows_valid(p, bounds[k], bounds[k + 1], n, seen[k].data()); });
  detail::run_parallel(std::move(tasks), threads);
  if (std::find(ok.begin(), ok.end(), 0) != ok.end()) return false;
  for (const auto& flags : seen)
    for (std::size_t e = 0; e < p.events; ++e) alphabet[e] |= flags[e];
  return true;
}

// The checks of from_parts and from_borrowed: sizes, offsets, and every row (on the machine's
// cores for large automata, each range of rows with its own event flags; a failure is looked
// for again in order, so the error is the first one whatever the threads). The events seen
// join `alphabet`.
void check_csr(const csr_view& p, std::size_t n, std::size_t marked, std::size_t costs,
               std::size_t names, state_id initial, std::vector<unsigned char>& alphabet) {
  if (p.offsets.size() != n + 1 || marked != n || (names != 0 && names != n))
    throw model_error("automaton parts: per-state arrays differ in size");
  if (p.offsets.front() != 0 || p.offsets.back() != p.transitions.size())
    throw model_error("automaton parts: offsets do not span the transitions");
  if (costs != 0 && costs != p.transitions.size())
    throw model_error("automaton parts: costs do not match the transitions");
  if (initial != no_state && initial >= n)
    throw model_error("automaton parts: initial state out of range");
  alphabet.resize(p.events, 0);
  if (check_rows_parallel(p, n, alphabet)) return;
  for (state_id s = 0; s < n; ++s) {
    if (p.offsets[s + 1] < p.offsets[s] || p.offsets[s + 1] > p.transitions.size())
      throw model_error(fmt::format("automaton parts: offsets of state {} are not a row", s));
    for (auto i = p.offsets[s]; i < p.offsets[s + 1]; ++i) {
      const transition& t = p.transitions[i];
      if (t.target >= n || t.event >= p.events)
        throw model_error("automaton parts: transition out of range");
      if (i > p.offsets[s] && p.transitions[i - 1].event >= t.event)
        throw model_error(
            fmt::format("automaton parts: state {} not sorted or nondeterministic", s));
      alphabet[t.event] = 1;
    }
  }
}

}  // namespace

automaton::automaton() : events_(std::make_shared<event_table>()), offsets_(1, 0) {}

std::vector<event_id> automaton::alphabet() const {
  std::vector<event_id> out;
  for (event_id e = 0; e < alphabet_.size(); ++e)
    if (alphabet_[e]) out.push_back(e);
  return out;
}

state_id automaton::next(state_id s, event_id e) const {
  std::size_t i = find_transition(s, e);
  return i == npos ? no_state : transitions_[i].target;
}

std::size_t automaton::find_transition(state_id s, event_id e) const {
  auto row = out(s);
  auto it = std::lower_bound(row.begin(), row.end(), e,
                             [](const transition& t, event_id v) { return t.event < v; });
  if (it == row.end() || it->event != e) return npos;
  return offsets_[s] + static_cast<std::size_t>(it - row.begin());
}

void automaton::set_chi(state_id s, double value) {
  check_chi(value, [&] { return fmt::format("state '{}'", state_name(s)); });
  chi_.writable()[s] = value;
}

void automaton::set_costs(std::vector<double> costs) {
  if (!costs.empty() && costs.size() != transitions_.size()) {
    throw model_error(
        fmt::format("{} costs given for {} transitions", costs.size(), transitions_.size()));
  }
  costs_ = std::move(costs);
}

void automaton::swap_costs(std::vector<double>& costs) {
  if (!costs.empty() && costs.size() != transitions_.size()) {
    throw model_error(
        fmt::format("{} costs given for {} transitions", costs.size(), transitions_.size()));
  }
  costs_.writable().swap(costs);
}

void automaton::set_cost(std::size_t transition_index, double cost) {
  std::vector<double>& costs = costs_.writable();
  if (costs.empty()) costs.assign(transitions_.size(), 0.0);
  costs.at(transition_index) = cost;
}

std::string automaton::state_name(state_id s) const {
  if (!names_.empty() && !names_[s].empty()) return names_[s];
  return std::to_string(s);
}

std::optional<state_id> automaton::find_state(std::string_view name) const {
  if (!name_index_) {
    auto index = std::make_shared<std::vector<std::pair<std::string_view, state_id>>>();
    if (!names_.empty()) {
      index->reserve(names_.size());
      for (state_id s = 0; s < names_.size(); ++s) index->emplace_back(names_[s], s);
      std::sort(index->begin(), index->end());
    }
    name_index_ = std::move(index);
  }
  const auto& index = *name_index_;
  auto it = std::lower_bound(index.begin(), index.end(), name,
                             [](const auto& p, std::string_view v) { return p.first < v; });
  if (it != index.end() && it->first == name) return it->second;
  if (names_.empty()) {
    // Unnamed automata are addressed by index text.
    state_id s = 0;
    auto [ptr, ec] = std::from_chars(name.data(), name.data() + name.size(), s);
    if (ec == std::errc{} && ptr == name.data() + name.size() && s < num_states()) return s;
  }
  return std::nullopt;
}

std::vector<std::string> automaton::state_names() const {
  std::vector<std::string> out;
  out.reserve(num_states());
  for (state_id s = 0; s < num_states(); ++s) out.push_back(state_name(s));
  return out;
}

void automaton::set_state_names(std::vector<std::string> names) {
  if (!names.empty() && names.size() != num_states()) {
    throw model_error(fmt::format("{} names given for {} states", names.size(), num_states()));
  }
  names_ = std::move(names);
  name_index_.reset();
}

std::size_t automaton::num_marked() const {
  return static_cast<std::size_t>(std::count(marked_.begin(), marked_.end(), 1));
}

// What from_parts and from_borrowed share: the checks, and every member but the five arrays.
template <class Parts>
automaton automaton::checked_shell(Parts& p) {
  if (!p.events) p.events = std::make_shared<event_table>();
  if (p.offsets.empty()) throw model_error("automaton parts: per-state arrays differ in size");
  check_csr({p.offsets, p.transitions, p.events->size()}, p.chi.size(), p.marked.size(),
            p.costs.size(), p.names.size(), p.initial, p.alphabet);
  automaton a;
  a.name_ = std::move(p.name);
  a.events_ = std::move(p.events);
  a.alphabet_ = std::move(p.alphabet);
  a.names_ = std::move(p.names);
  a.initial_ = p.initial;
  return a;
}

automaton automaton::from_parts(parts p) {
  automaton a = checked_shell(p);
  a.offsets_ = std::move(p.offsets);
  a.transitions_ = std::move(p.transitions);
  a.costs_ = std::move(p.costs);
  a.chi_ = std::move(p.chi);
  a.marked_ = std::move(p.marked);
  return a;
}

automaton automaton::from_borrowed(borrowed_parts p) {
  automaton a = checked_shell(p);
  a.offsets_ = detail::array_store<std::uint64_t>::borrow(p.offsets, p.owner);
  a.transitions_ = detail::array_store<transition>::borrow(p.transitions, p.owner);
  if (!p.costs.empty()) a.costs_ = detail::array_store<double>::borrow(p.costs, p.owner);
  a.chi_ = detail::array_store<double>::borrow(p.chi, p.owner);
  a.marked_ = detail::array_store<unsigned char>::borrow(p.marked, p.owner);
  return a;
}

automaton_builder::automaton_builder(event_table_ptr events, std::string name)
    : events_(std::move(events)), name_(std::move(name)) {
  if (!events_) events_ = std::make_shared<event_table>();
  alphabet_.assign(events_->size(), 0);
}

state_id automaton_builder::add_state(std::string name, double chi) {
  if (chi_.size() >= no_state) throw model_error("too many states");
  auto id = static_cast<state_id>(chi_.size());
  check_chi(chi, [&] {
    return name.empty() ? fmt::format("state {}", id) : fmt::format("state '{}'", name);
  });
  chi_.push_back(chi);
  marked_.push_back(-1);
  if (!name.empty()) any_name_ = true;
  names_.push_back(std::move(name));
  return id;
}

void automaton_builder::reserve(std::size_t states, std::size_t transitions) {
  chi_.reserve(states);
  marked_.reserve(states);
  names_.reserve(states);
  pending_.reserve(transitions);
}

void automaton_builder::add_transition(state_id from, event_id e, state_id to,
                                       std::optional<double> cost) {
  if (from >= chi_.size() || to >= chi_.size())
    throw model_error("transition refers to a state that does not exist");
  if (e >= events_->size()) throw model_error("transition refers to an event that does not exist");
  if (cost) any_cost_ = true;
  add_to_alphabet(e);
  pending_.push_back({from, e, to, cost.value_or(0.0)});
}

void automaton_builder::add_to_alphabet(event_id e) {
  if (e >= events_->size()) throw model_error("alphabet refers to an event that does not exist");
  if (alphabet_.size() < events_->size()) alphabet_.resize(events_->size(), 0);
  alphabet_[e] = 1;
}

void automaton_builder::set_initial(state_id s) {
  if (s >= chi_.size()) throw model_error("initial state does not exist");
  initial_ = s;
}

void automaton_builder::set_chi(state_id s, double chi) {
  check_chi(chi, [&] {
    return names_.at(s).empty() ? fmt::format("state {}", s) : fmt::format("state '{}'", names_[s]);
  });
  chi_.at(s) = chi;
}

void automaton_builder::set_marked(state_id s, bool marked) {
  marked_.at(s) = marked ? 1 : 0;
}

automaton automaton_builder::build() && {
  const std::size_t n = chi_.size();
  auto name_of = [&](state_id s) { return names_[s].empty() ? std::to_string(s) : names_[s]; };
  std::stable_sort(pending_.begin(), pending_.end(), [](const pending& a, const pending& b) {
    return a.from != b.from ? a.from < b.from : a.event < b.event;
  });
  automaton::parts p;
  p.name = std::move(name_);
  p.events = events_;
  p.offsets.assign(n + 1, 0);
  p.transitions.reserve(pending_.size());
  if (any_cost_) p.costs.reserve(pending_.size());
  for (std::size_t i = 0; i < pending_.size(); ++i) {
    const pending& t = pending_[i];
    if (!p.transitions.empty() && i > 0 && pending_[i - 1].from == t.from &&
        pending_[i - 1].event == t.event) {
      const pending& prev = pending_[i - 1];
      if (prev.to != t.to) {
        throw model_error(fmt::format(
            "nondeterministic: state '{}' has two transitions on event '{}' (to '{}' and to '{}')",
            name_of(t.from), events_->name(t.event), name_of(prev.to), name_of(t.to)));
      }
      if (any_cost_ && prev.cost != t.cost) {
        throw model_error(fmt::format(
            "transition '{}' --{}--> '{}' is listed twice with different costs ({} and {})",
            name_of(t.from), events_->name(t.event), name_of(t.to), prev.cost, t.cost));
      }
      continue;  // the same transition listed twice counts once
    }
    p.transitions.push_back({t.event, t.to});
    if (any_cost_) p.costs.push_back(t.cost);
    ++p.offsets[t.from + 1];
  }
  std::partial_sum(p.offsets.begin(), p.offsets.end(), p.offsets.begin());
  p.chi = std::move(chi_);
  p.marked.resize(n);
  for (std::size_t s = 0; s < n; ++s)
    p.marked[s] = marked_[s] < 0 ? (p.chi[s] != 0.0) : static_cast<unsigned char>(marked_[s]);
  if (any_name_) p.names = std::move(names_);
  alphabet_.resize(events_->size(), 0);
  p.alphabet = std::move(alphabet_);
  p.initial = initial_;
  pending_.clear();
  return automaton::from_parts(std::move(p));
}

}  // namespace musel
