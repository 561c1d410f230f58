#include "musel/supcon/supcon.hpp"

#include <fmt/format.h>
#include <algorithm>
#include <limits>
#include <optional>

#include "musel/error.hpp"
#include "util/hash.hpp"

namespace musel {

namespace {

constexpr event_id no_event = std::numeric_limits<event_id>::max();

// For each plant event, the spec's id for it, or no_event when the spec does not have it in
// its alphabet (then the spec is taken to self-loop it everywhere). Throws when the spec's
// alphabet reaches outside the plant's.
std::vector<event_id> spec_events(const automaton& plant, const automaton& spec) {
  const event_table& pt = plant.events();
  const event_table& st = spec.events();
  const bool shared = plant.events_ptr() == spec.events_ptr();
  std::vector<event_id> of(pt.size(), no_event);
  std::vector<std::string> missing;
  for (event_id e : spec.alphabet()) {
    std::optional<event_id> p = shared ? std::optional<event_id>(e) : pt.find(st.name(e));
    if (!p || !plant.in_alphabet(*p)) {
      missing.push_back(st.name(e));
      continue;
    }
    of[*p] = e;
  }
  if (!missing.empty()) {
    std::string list;
    for (const auto& m : missing) list += fmt::format("{}'{}'", list.empty() ? "" : ", ", m);
    std::vector<std::string> plant_events;
    for (event_id e : plant.alphabet()) plant_events.push_back(pt.name(e));
    throw model_error(
        fmt::format("supcon: the specification uses event{} {} that the plant does not "
                    "have{}",
                    missing.size() == 1 ? "" : "s", list,
                    missing.size() == 1 ? did_you_mean(missing[0], plant_events) : ""));
  }
  return of;
}

using detail::fmix64;

// The accessible part of plant × spec, built breadth first. A state where the plant can do
// an uncontrollable event the spec refuses is flagged `bad` and not expanded: it is removed
// anyway, and what lies only behind it is then inaccessible.
struct product {
  std::vector<state_id> plant_state, spec_state;
  std::vector<std::uint64_t> offsets{0};
  std::vector<transition> trans;
  std::vector<std::uint64_t> plant_transition;  // index into plant.transitions(), per transition
  std::vector<unsigned char> bad;
  std::vector<event_id> bad_event;  // per state: the uncontrollable event the spec refuses

  std::vector<state_id> slots;
  unsigned bits = 0;

  static std::uint64_t hash(state_id p, state_id k) { return fmix64(p | (std::uint64_t{k} << 32)); }

  void rehash(unsigned new_bits) {
    bits = new_bits;
    slots.assign(std::size_t{1} << bits, no_state);
    const std::size_t mask = slots.size() - 1;
    for (state_id s = 0; s < plant_state.size(); ++s) {
      std::size_t i = static_cast<std::size_t>(hash(plant_state[s], spec_state[s]) >> (64 - bits));
      while (slots[i] != no_state) i = (i + 1) & mask;
      slots[i] = s;
    }
  }

  state_id find_or_add(state_id p, state_id k) {
    const std::size_t mask = slots.size() - 1;
    std::size_t i = static_cast<std::size_t>(hash(p, k) >> (64 - bits));
    for (; slots[i] != no_state; i = (i + 1) & mask) {
      const state_id s = slots[i];
      if (plant_state[s] == p && spec_state[s] == k) return s;
    }
    if (plant_state.size() >= no_state - 1) throw model_error("supcon: more than 2^32 - 2 states");
    const auto s = static_cast<state_id>(plant_state.size());
    plant_state.push_back(p);
    spec_state.push_back(k);
    slots[i] = s;
    if (plant_state.size() * 2 > slots.size()) rehash(bits + 1);
    return s;
  }

  void build(const automaton& plant, const automaton& spec, const std::vector<event_id>& spec_of) {
    const event_table& events = plant.events();
    rehash(10);
    find_or_add(plant.initial(), spec.initial());
    for (state_id s = 0; s < plant_state.size(); ++s) {
      const state_id p = plant_state[s], k = spec_state[s];
      const std::size_t row_start = trans.size();
      bool blocked = false;
      event_id refused = no_event;
      const std::uint64_t first = plant.offsets()[p];
      const auto row = plant.out(p);
      for (std::size_t j = 0; j < row.size(); ++j) {
        const transition& t = row[j];
        const event_id se = spec_of[t.event];
        const state_id k2 = se == no_event ? k : spec.next(k, se);
        if (k2 == no_state) {
          if (!events.controllable(t.event)) {
            blocked = true;
            refused = t.event;
            break;
          }
          continue;
        }
        trans.push_back({t.event, find_or_add(t.target, k2)});
        plant_transition.push_back(first + j);
      }
      if (blocked) {
        trans.resize(row_start);
        plant_transition.resize(row_start);
      }
      bad.push_back(blocked ? 1 : 0);
      bad_event.push_back(refused);
      offsets.push_back(trans.size());
    }
    slots = {};
  }
};

}  // namespace

std::string controllability_mismatch(const automaton& plant, const automaton& spec) {
  const event_table& pt = plant.events();
  const event_table& st = spec.events();
  if (plant.events_ptr() == spec.events_ptr()) return {};
  bool declares = false;
  for (event_id e : spec.alphabet()) declares = declares || st.controllable(e);
  if (!declares) return {};  // a plain generator: no controllability of its own
  for (event_id e : spec.alphabet()) {
    const std::optional<event_id> p = pt.find(st.name(e));
    if (!p || !plant.in_alphabet(*p) || pt.controllable(*p) == st.controllable(e)) continue;
    return fmt::format(
        "event '{}' is {} in the specification but {} in the plant; declare it the same in "
        "both (controllability is the plant's)",
        st.name(e), st.controllable(e) ? "controllable" : "uncontrollable",
        pt.controllable(*p) ? "controllable" : "uncontrollable");
  }
  return {};
}

namespace {
// The sentence of supcon_result::why_empty: the chain from the initial state, at most a few
// steps shown, to the removal that started it.
std::string why_empty(const automaton& plant, const automaton& spec, const product& g,
                      const std::vector<state_id>& pulled_by) {
  if (plant.initial() == no_state) return "the plant has no initial state";
  if (spec.initial() == no_state) return "the specification has no initial state";
  const event_table& events = plant.events();
  auto name = [&](state_id s) {
    return fmt::format("({}|{})", plant.state_name(g.plant_state[s]),
                       spec.state_name(g.spec_state[s]));
  };
  std::string chain = name(0);
  state_id s = 0;
  std::size_t steps = 0;
  constexpr std::size_t shown = 6;
  while (pulled_by[s] != no_state && steps < g.plant_state.size()) {
    const state_id next = pulled_by[s];
    event_id e = no_event;
    for (auto i = g.offsets[s]; i < g.offsets[s + 1]; ++i)
      if (g.trans[i].target == next && !events.controllable(g.trans[i].event)) {
        e = g.trans[i].event;
        break;
      }
    if (steps < shown)
      chain += fmt::format(" --{}--> {}", e == no_event ? "?" : events.name(e), name(next));
    else if (steps == shown)
      chain += " --> ...";
    s = next;
    ++steps;
  }
  if (steps >= shown) chain += fmt::format(" {}", name(s));
  const std::string start =
      steps == 0 ? fmt::format("the initial state {}", chain)
                 : fmt::format("uncontrollable events lead from the initial state: {}", chain);
  if (g.bad[s] && g.bad_event[s] != no_event)
    return fmt::format("{}, where the specification refuses the plant's uncontrollable event '{}'",
                       start, events.name(g.bad_event[s]));
  return fmt::format("{}{} cannot reach a state marked in both the plant and the specification",
                     start, steps == 0 ? "" : ", which");
}
}  // namespace

supcon_result supcon(const automaton& plant, const automaton& spec) {
  const std::vector<event_id> spec_of = spec_events(plant, spec);
  const event_table& events = plant.events();

  product g;
  if (plant.initial() != no_state && spec.initial() != no_state) g.build(plant, spec, spec_of);
  const std::size_t n = g.plant_state.size();

  // Reverse adjacency, split so that the uncontrollable predecessors of a state come first.
  std::vector<std::uint64_t> rev_offsets(n + 1, 0), rev_uncontrollable_end(n, 0);
  for (const transition& t : g.trans) ++rev_offsets[t.target + 1];
  for (std::size_t s = 0; s < n; ++s) rev_offsets[s + 1] += rev_offsets[s];
  std::vector<state_id> rev(g.trans.size());
  {
    std::vector<std::uint64_t> fill(rev_offsets.begin(), rev_offsets.end() - 1);
    for (int pass = 0; pass < 2; ++pass) {
      for (state_id s = 0; s < n; ++s) {
        for (auto i = g.offsets[s]; i < g.offsets[s + 1]; ++i) {
          const transition& t = g.trans[i];
          if (events.controllable(t.event) == (pass == 1)) rev[fill[t.target]++] = s;
        }
      }
      if (pass == 0) std::copy(fill.begin(), fill.end(), rev_uncontrollable_end.begin());
    }
  }

  // Removal is monotone: a removed state never comes back. Removing a state makes its
  // uncontrollable predecessors uncontrollable in turn (worklist over the reverse adjacency);
  // coaccessibility is then recomputed on what is left, until nothing changes.
  std::vector<unsigned char> removed(n, 0);
  std::vector<state_id> work;
  // Why each state went: the removed successor that pulled it out by an uncontrollable event
  // (no_state: it was bad itself, or could not reach a marked state). For why_empty.
  std::vector<state_id> pulled_by(n, no_state);
  auto remove = [&](state_id s) {
    if (!removed[s]) {
      removed[s] = 1;
      work.push_back(s);
    }
  };
  for (state_id s = 0; s < n; ++s)
    if (g.bad[s]) remove(s);
  std::vector<unsigned char> coaccessible(n);
  std::vector<state_id> stack;
  for (;;) {
    while (!work.empty()) {
      const state_id s = work.back();
      work.pop_back();
      for (auto i = rev_offsets[s]; i < rev_uncontrollable_end[s]; ++i) {
        if (!removed[rev[i]]) pulled_by[rev[i]] = s;
        remove(rev[i]);
      }
    }
    std::fill(coaccessible.begin(), coaccessible.end(), 0);
    stack.clear();
    for (state_id s = 0; s < n; ++s) {
      if (!removed[s] && plant.marked(g.plant_state[s]) && spec.marked(g.spec_state[s])) {
        coaccessible[s] = 1;
        stack.push_back(s);
      }
    }
    while (!stack.empty()) {
      const state_id s = stack.back();
      stack.pop_back();
      for (auto i = rev_offsets[s]; i < rev_offsets[s + 1]; ++i) {
        const state_id p = rev[i];
        if (!removed[p] && !coaccessible[p]) {
          coaccessible[p] = 1;
          stack.push_back(p);
        }
      }
    }
    for (state_id s = 0; s < n; ++s)
      if (!removed[s] && !coaccessible[s]) remove(s);
    if (work.empty()) break;
  }

  // The accessible part of what is left, numbered breadth first.
  std::vector<state_id> renumber(n, no_state), order;
  if (n > 0 && !removed[0]) {
    renumber[0] = 0;
    order.push_back(0);
    for (std::size_t head = 0; head < order.size(); ++head) {
      const state_id s = order[head];
      for (auto i = g.offsets[s]; i < g.offsets[s + 1]; ++i) {
        const state_id t = g.trans[i].target;
        if (!removed[t] && renumber[t] == no_state) {
          renumber[t] = static_cast<state_id>(order.size());
          order.push_back(t);
        }
      }
    }
  }

  automaton::parts out;
  out.name = plant.name().empty() || spec.name().empty()
                 ? std::string("supcon")
                 : fmt::format("supcon({},{})", plant.name(), spec.name());
  out.events = plant.events_ptr();
  out.alphabet.assign(events.size(), 0);
  for (event_id e : plant.alphabet()) out.alphabet[e] = 1;
  const std::size_t m = order.size();
  out.offsets.reserve(m + 1);
  out.offsets.push_back(0);
  out.chi.reserve(m);
  out.marked.reserve(m);
  const bool costs = plant.has_costs();
  const bool names = plant.has_state_names() && spec.has_state_names();
  supcon_result r;
  r.plant_state.reserve(m);
  r.spec_state.reserve(m);
  for (const state_id s : order) {
    const state_id p = g.plant_state[s], k = g.spec_state[s];
    for (auto i = g.offsets[s]; i < g.offsets[s + 1]; ++i) {
      const transition& t = g.trans[i];
      if (renumber[t.target] == no_state) continue;
      out.transitions.push_back({t.event, renumber[t.target]});
      if (costs) out.costs.push_back(plant.costs()[g.plant_transition[i]]);
    }
    out.offsets.push_back(out.transitions.size());
    out.chi.push_back(plant.chi(p));
    out.marked.push_back(plant.marked(p) && spec.marked(k) ? 1 : 0);
    if (names) out.names.push_back(plant.state_name(p) + "|" + spec.state_name(k));
    r.plant_state.push_back(p);
    r.spec_state.push_back(k);
  }
  if (m > 0) out.initial = 0;
  r.supervisor = automaton::from_parts(std::move(out));
  if (m == 0) r.why_empty = why_empty(plant, spec, g, pulled_by);
  return r;
}

}  // namespace musel
