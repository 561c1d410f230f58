#include "musel/synth/supervisor.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>
#include <unordered_set>

#include "musel/error.hpp"
#include "musel/measure/measure.hpp"
#include "synth/wait_event.hpp"

namespace musel {

std::string to_string(convention c) {
  switch (c) {
    case convention::redistribute:
      return "redistribute";
    case convention::selfloop:
      return "selfloop";
  }
  return "redistribute";
}

convention parse_convention(const std::string& name) {
  if (name == "redistribute") return convention::redistribute;
  if (name == "selfloop") return convention::selfloop;
  throw model_error(fmt::format("unknown convention '{}' (redistribute or selfloop){}", name,
                                did_you_mean(name, {"redistribute", "selfloop"})));
}

namespace detail {

wait_event make_wait_event(const automaton& plant) {
  const std::string name(disabled_event_name);
  if (auto id = plant.events().find(name)) {
    if (plant.events().controllable(*id))
      throw model_error(fmt::format(
          "the plant has a controllable event '{}', the name the self-loop convention reserves "
          "for the cost of disabled events",
          name));
    for (state_id s = 0; s < plant.num_states(); ++s)
      for (const auto& t : plant.out(s))
        if (t.event == *id && t.target != s)
          throw model_error(fmt::format(
              "the plant's event '{}' leaves state '{}'; the self-loop convention reserves that "
              "name for self-loops carrying the cost of disabled events",
              name, plant.state_name(s)));
    return {plant.events_ptr(), *id};
  }
  auto table = std::make_shared<event_table>(plant.events());
  event_id id = table->add(name, false);
  return {std::move(table), id};
}

}  // namespace detail

state_feedback permissive(const automaton& plant) {
  return {std::vector<bool>(plant.num_transitions(), true)};
}

void validate(const automaton& plant, const state_feedback& f) {
  if (f.enabled.size() != plant.num_transitions())
    throw model_error(fmt::format("state feedback has {} flags for a plant with {} transitions",
                                  f.enabled.size(), plant.num_transitions()));
  const auto tr = plant.transitions();
  const auto off = plant.offsets();
  for (state_id s = 0; s < plant.num_states(); ++s)
    for (auto i = off[s]; i < off[s + 1]; ++i)
      if (!f.enabled[i] && !plant.events().controllable(tr[i].event))
        throw model_error(
            fmt::format("the supervisor disables the uncontrollable event '{}' at state '{}'",
                        plant.events().name(tr[i].event), plant.state_name(s)));
}

std::vector<event_id> enabled_controllable(const automaton& plant, const state_feedback& f,
                                           state_id s) {
  std::vector<event_id> out;
  const auto off = plant.offsets();
  const auto tr = plant.transitions();
  for (auto i = off[s]; i < off[s + 1]; ++i)
    if (plant.events().controllable(tr[i].event) && f.enabled.at(i)) out.push_back(tr[i].event);
  return out;
}

std::vector<controlled_state> controlled_states(const automaton& plant, const state_feedback& f) {
  std::vector<controlled_state> out;
  for (state_id s = 0; s < plant.num_states(); ++s) {
    bool has = false;
    for (const auto& t : plant.out(s)) has |= plant.events().controllable(t.event);
    if (has) out.push_back({s, enabled_controllable(plant, f, s)});
  }
  return out;
}

state_feedback state_feedback_from_names(
    const automaton& plant,
    const std::vector<std::pair<std::string, std::vector<std::string>>>& enabled) {
  state_feedback f = permissive(plant);
  std::vector<bool> seen(plant.num_states(), false);
  const auto off = plant.offsets();
  const auto tr = plant.transitions();
  const event_table& ev = plant.events();
  for (const auto& [state_name, events] : enabled) {
    auto s = plant.find_state(state_name);
    if (!s)
      throw model_error(fmt::format("policy: no state '{}' in the plant{}", state_name,
                                    did_you_mean(state_name, plant.state_names())));
    if (seen[*s]) throw model_error(fmt::format("policy: state '{}' listed twice", state_name));
    seen[*s] = true;
    std::vector<std::string> defined;
    for (auto i = off[*s]; i < off[*s + 1]; ++i) {
      defined.push_back(ev.name(tr[i].event));
      if (ev.controllable(tr[i].event)) f.enabled[i] = false;
    }
    for (const auto& name : events) {
      auto e = ev.find(name);
      std::size_t i = e ? plant.find_transition(*s, *e) : automaton::npos;
      if (i == automaton::npos)
        throw model_error(fmt::format("policy: event '{}' is not defined at state '{}'{}", name,
                                      state_name, did_you_mean(name, defined)));
      if (!ev.controllable(*e))
        throw model_error(fmt::format(
            "policy: event '{}' at state '{}' is uncontrollable (always enabled); list only "
            "controllable events",
            name, state_name));
      f.enabled[i] = true;
    }
  }
  return f;
}

namespace {

struct loop_builder {
  automaton::parts parts;
  std::vector<std::size_t> plant_transition;
};

std::vector<unsigned char> alphabet_flags(const automaton& plant, std::size_t table_size) {
  std::vector<unsigned char> flags(table_size, 0);
  for (event_id e : plant.alphabet()) flags[e] = 1;
  return flags;
}

struct pending_transition {
  transition t;
  double cost;
  std::size_t plant_index;
};

// Costs of one closed-loop state from its plant state's enabled transitions (appended to
// `out` in event order) and the convention; the disabled cost goes to a self-loop at `self`.
void emit_state(std::span<const pending_transition> enabled, double total, double disabled_mass,
                std::size_t disabled_count, convention c, state_id self, event_id wait,
                loop_builder& b) {
  std::vector<pending_transition> row(enabled.begin(), enabled.end());
  if (disabled_count > 0) {
    if (c == convention::redistribute) {
      double e = 0.0;
      for (const auto& r : row) e += r.cost;
      if (e > 0.0)
        for (auto& r : row) r.cost *= total / e;
    } else if (disabled_mass > 0.0) {
      auto it = std::find_if(row.begin(), row.end(),
                             [&](const pending_transition& r) { return r.t.event == wait; });
      if (it != row.end()) {
        it->cost += disabled_mass;
      } else {
        row.push_back({{wait, self}, disabled_mass, automaton::npos});
        std::sort(row.begin(), row.end(),
                  [](const auto& x, const auto& y) { return x.t.event < y.t.event; });
      }
    }
  }
  for (const auto& r : row) {
    b.parts.transitions.push_back(r.t);
    b.parts.costs.push_back(r.cost);
    b.plant_transition.push_back(r.plant_index);
  }
  b.parts.offsets.push_back(b.parts.transitions.size());
}

}  // namespace

closed_loop apply(const automaton& plant, const state_feedback& f, convention c) {
  validate_costs(plant);
  validate(plant, f);
  const auto tr = plant.transitions();
  const auto off = plant.offsets();
  const auto cost = plant.costs();
  const std::size_t n = plant.num_states();

  bool needs_wait = false;
  if (c == convention::selfloop)
    for (std::size_t i = 0; i < tr.size() && !needs_wait; ++i)
      needs_wait = !f.enabled[i] && cost[i] > 0.0;
  detail::wait_event wait{plant.events_ptr(), 0};
  if (needs_wait) wait = detail::make_wait_event(plant);

  closed_loop cl;
  cl.conv = c;
  cl.on_plant_states = true;
  loop_builder b;
  b.parts.name = plant.name().empty() ? "closed loop" : plant.name() + " (closed loop)";
  b.parts.events = wait.table;
  b.parts.alphabet = alphabet_flags(plant, wait.table->size());
  b.parts.offsets.reserve(n + 1);
  b.parts.offsets.push_back(0);
  b.parts.transitions.reserve(tr.size());
  b.parts.costs.reserve(tr.size());
  std::vector<pending_transition> row;
  for (state_id s = 0; s < n; ++s) {
    row.clear();
    double total = 0.0;
    double disabled_mass = 0.0;
    std::size_t disabled_count = 0;
    for (auto i = off[s]; i < off[s + 1]; ++i) {
      total += cost[i];
      if (f.enabled[i]) {
        row.push_back({tr[i], cost[i], i});
      } else {
        disabled_mass += cost[i];
        ++disabled_count;
        cl.disabled.push_back({s, i});
      }
    }
    emit_state(row, total, disabled_mass, disabled_count, c, s, wait.id, b);
  }
  b.parts.chi.assign(plant.chi().begin(), plant.chi().end());
  b.parts.marked.resize(n);
  for (state_id s = 0; s < n; ++s) b.parts.marked[s] = plant.marked(s) ? 1 : 0;
  if (plant.has_state_names()) b.parts.names = plant.state_names();
  b.parts.initial = plant.initial();
  cl.loop = automaton::from_parts(std::move(b.parts));
  cl.plant_state.resize(n);
  for (state_id s = 0; s < n; ++s) cl.plant_state[s] = s;
  cl.plant_transition = std::move(b.plant_transition);
  return cl;
}

closed_loop apply(const automaton& plant, const automaton& sup, convention c) {
  validate_costs(plant);
  if (plant.initial() == no_state)
    throw model_error("the plant has no initial state, so it has no closed loop");
  if (sup.initial() == no_state)
    throw model_error(fmt::format("the supervisor{} has no initial state (an empty supervisor?)",
                                  sup.name().empty() ? "" : " '" + sup.name() + "'"));
  const event_table& pev = plant.events();
  const event_table& sev = sup.events();
  // Plant event -> supervisor event (or none when outside the supervisor's alphabet).
  constexpr event_id none = static_cast<event_id>(-1);
  std::vector<event_id> to_sup(pev.size(), none);
  for (event_id se : sup.alphabet()) {
    auto pe = pev.find(sev.name(se));
    if (!pe || !plant.in_alphabet(*pe))
      throw model_error(fmt::format("the supervisor uses event '{}', which the plant does not have",
                                    sev.name(se)));
    to_sup[*pe] = se;
  }
  const auto tr = plant.transitions();
  const auto off = plant.offsets();
  const auto cost = plant.costs();

  detail::wait_event wait{plant.events_ptr(), 0};
  bool wait_made = false;

  closed_loop cl;
  cl.conv = c;
  cl.on_plant_states = false;
  loop_builder b;
  const std::string sup_name = sup.name().empty() ? "supervisor" : sup.name();
  b.parts.name = sup_name + "/" + (plant.name().empty() ? "plant" : plant.name());
  b.parts.offsets.push_back(0);

  std::unordered_map<std::uint64_t, state_id> index;
  std::vector<std::pair<state_id, state_id>> states;
  auto key = [](state_id p, state_id s) { return (std::uint64_t{p} << 32) | s; };
  auto intern = [&](state_id p, state_id s) {
    auto [it, fresh] = index.try_emplace(key(p, s), static_cast<state_id>(states.size()));
    if (fresh) {
      if (states.size() >= no_state) throw model_error("closed loop: too many states");
      states.emplace_back(p, s);
    }
    return it->second;
  };
  intern(plant.initial(), sup.initial());
  std::vector<pending_transition> row;
  for (state_id x = 0; x < states.size(); ++x) {
    const auto [p, s] = states[x];
    row.clear();
    double total = 0.0;
    double disabled_mass = 0.0;
    std::size_t disabled_count = 0;
    for (auto i = off[p]; i < off[p + 1]; ++i) {
      total += cost[i];
      const event_id e = tr[i].event;
      state_id s2 = s;
      if (to_sup[e] != none) {
        s2 = sup.next(s, to_sup[e]);
        if (s2 == no_state) {
          if (!pev.controllable(e))
            throw model_error(fmt::format(
                "the supervisor disables the uncontrollable event '{}' at plant state '{}' "
                "(supervisor state '{}'); a supervisor may disable controllable events only "
                "(compute one with supcon)",
                pev.name(e), plant.state_name(p), sup.state_name(s)));
          disabled_mass += cost[i];
          ++disabled_count;
          cl.disabled.push_back({x, i});
          continue;
        }
      }
      row.push_back({{e, intern(tr[i].target, s2)}, cost[i], i});
    }
    if (c == convention::selfloop && disabled_mass > 0.0 && !wait_made) {
      wait = detail::make_wait_event(plant);
      wait_made = true;
    }
    emit_state(row, total, disabled_mass, disabled_count, c, x, wait.id, b);
  }
  b.parts.events = wait.table;
  b.parts.alphabet = alphabet_flags(plant, wait.table->size());
  const std::size_t n = states.size();
  b.parts.chi.resize(n);
  b.parts.marked.resize(n);
  b.parts.names.resize(n);
  cl.plant_state.resize(n);
  for (state_id x = 0; x < n; ++x) {
    const auto [p, s] = states[x];
    b.parts.chi[x] = plant.chi(p);
    b.parts.marked[x] = plant.marked(p) && sup.marked(s) ? 1 : 0;
    b.parts.names[x] = plant.state_name(p) + "|" + sup.state_name(s);
    cl.plant_state[x] = p;
  }
  b.parts.initial = 0;
  cl.loop = automaton::from_parts(std::move(b.parts));
  cl.plant_transition = std::move(b.plant_transition);
  return cl;
}

closed_loop apply(const automaton& plant, const supervisor& s, convention c) {
  return std::visit([&](const auto& x) { return apply(plant, x, c); }, s);
}

double closed_loop_mu_initial(const automaton& costed_plant, const supervisor& s, convention c) {
  closed_loop cl = apply(costed_plant, s, c);
  if (cl.loop.initial() == no_state)
    throw model_error("the closed loop has no initial state (the supervisor is empty)");
  return measure(cl.loop).mu[cl.loop.initial()];
}

dominance compare_closed_loops(const closed_loop& a, std::span<const double> mu_a,
                               const closed_loop& b, std::span<const double> mu_b,
                               double tolerance) {
  if (mu_a.size() != a.loop.num_states() || mu_b.size() != b.loop.num_states())
    throw model_error("compare_closed_loops: a measure vector does not fit its closed loop");
  if (a.loop.initial() == no_state || b.loop.initial() == no_state)
    throw model_error("compare_closed_loops: a closed loop has no initial state");
  dominance d;
  d.largest_gain = -std::numeric_limits<double>::infinity();
  d.largest_loss = -std::numeric_limits<double>::infinity();
  std::unordered_set<std::uint64_t> seen;
  std::vector<std::pair<state_id, state_id>> stack;
  auto visit = [&](state_id x, state_id y) {
    if (seen.insert((std::uint64_t{x} << 32) | y).second) stack.emplace_back(x, y);
  };
  visit(a.loop.initial(), b.loop.initial());
  while (!stack.empty()) {
    auto [x, y] = stack.back();
    stack.pop_back();
    ++d.pairs;
    d.largest_gain = std::max(d.largest_gain, mu_a[x] - mu_b[y]);
    d.largest_loss = std::max(d.largest_loss, mu_b[y] - mu_a[x]);
    const auto off = a.loop.offsets();
    for (auto i = off[x]; i < off[x + 1]; ++i) {
      if (a.plant_transition[i] == automaton::npos) continue;
      const transition& t = a.loop.transitions()[i];
      std::size_t j = b.loop.find_transition(y, t.event);
      if (j == automaton::npos || b.plant_transition[j] == automaton::npos) continue;
      visit(t.target, b.loop.transitions()[j].target);
    }
  }
  d.first_dominates = d.largest_loss <= tolerance;
  d.second_dominates = d.largest_gain <= tolerance;
  return d;
}

loop_comparison compare_loops(std::vector<compared_loop> loops, double tolerance) {
  for (compared_loop& l : loops) {
    measure_result m = measure(l.cl.loop);
    if (m.report.status != solve_status::converged)
      throw model_error(fmt::format("the measure of '{}' did not converge", l.name));
    l.mu = std::move(m.mu);
  }
  loop_comparison c;
  const std::size_t k = loops.size();
  c.pairs.assign(k, std::vector<dominance>(k));
  for (std::size_t i = 0; i < k; ++i)
    for (std::size_t j = 0; j < k; ++j)
      if (i != j)
        c.pairs[i][j] =
            compare_closed_loops(loops[i].cl, loops[i].mu, loops[j].cl, loops[j].mu, tolerance);
  c.loops = std::move(loops);
  return c;
}

}  // namespace musel
