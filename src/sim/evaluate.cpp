// Table III and Figure 5: supervisors run over the same simulated missions.
#include "musel/sim/evaluate.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <optional>

#include "musel/error.hpp"
#include "musel/measure/measure.hpp"

namespace musel {

double mission_statistics::proceed_ratio() const {
  return units_found == 0
             ? 0.0
             : static_cast<double>(proceed_to_supply) / static_cast<double>(units_found);
}

namespace {

// The events of Table III that summarize() counts, resolved to ids of one event table.
struct counted_events {
  std::optional<event_id> blue, pink, enemy, proceed, finish, fail, fight, win, abort;

  counted_events(const event_table& ev, const scenario_events& names) {
    blue = ev.find(names.find_blue_unit);
    pink = ev.find(names.find_pink_unit);
    enemy = ev.find(names.find_enemy);
    proceed = ev.find(names.proceed_to_supply);
    finish = ev.find(names.finish_supply);
    fail = ev.find(names.fail_supply);
    fight = ev.find(names.fight_enemy);
    win = ev.find(names.win_fight);
    abort = ev.find(names.abort_mission);
  }

  void count(mission_statistics& s, event_id e) const {
    s.units_found += e == blue || e == pink;
    s.enemies_found += e == enemy;
    s.proceed_to_supply += e == proceed;
    s.finish_supply += e == finish;
    s.fail_supply += e == fail;
    s.fights += e == fight;
    s.wins += e == win;
    s.aborts += e == abort;
  }
};

void count_outcome(mission_statistics& s, mission_outcome o) {
  switch (o) {
    case mission_outcome::returned:
      ++s.returned;
      break;
    case mission_outcome::destroyed:
      ++s.destroyed;
      break;
    case mission_outcome::stranded:
      ++s.stranded;
      break;
    case mission_outcome::timeout:
      ++s.timeouts;
      break;
  }
}

}  // namespace

mission_statistics summarize(const simulator& sim, const run_result& r) {
  const counted_events counted(sim.events(), sim.world().events);
  mission_statistics s;
  s.name = r.policy;
  s.missions = r.missions.size();
  double sum = 0.0;
  for (const mission_result& m : r.missions) {
    for (event_id e : m.events) counted.count(s, e);
    s.events += m.events.size();
    s.unmodelled += m.unmodelled;
    s.waits += m.waits;
    s.resyncs += m.resynced;
    s.mission_time += m.duration;
    count_outcome(s, m.outcome);
    sum += m.performance;
    s.performance.push_back(m.performance);
    s.cumulative.push_back(sum);
  }
  s.robots_lost = s.destroyed + s.stranded;
  return s;
}

mission_statistics summarize_missions(const automaton& plant, const scenario_events& names,
                                      const std::vector<named_mission>& missions,
                                      std::string name) {
  if (plant.initial() == no_state)
    throw model_error("cannot replay missions: the plant has no initial state");
  // Counted events the plant does not know still count (they are unmodelled wherever they
  // happen), so they get ids past the plant's.
  event_table known = plant.events();
  for (const std::string* n : {&names.find_blue_unit, &names.find_pink_unit, &names.find_enemy,
                               &names.proceed_to_supply, &names.finish_supply, &names.fail_supply,
                               &names.fight_enemy, &names.win_fight, &names.abort_mission})
    if (!known.find(*n)) known.add(*n, false);
  const counted_events counted(known, names);
  mission_statistics s;
  s.name = std::move(name);
  s.missions = missions.size();
  double sum = 0.0;
  for (const named_mission& m : missions) {
    state_id q = plant.initial();
    double performance = 0.0;
    for (const std::string& n : m.events) {
      const std::optional<event_id> e = known.find(n);
      const state_id to = e && *e < plant.events().size() ? plant.next(q, *e) : no_state;
      if (e) counted.count(s, *e);
      if (to == no_state) {
        ++s.unmodelled;
        continue;
      }
      q = to;
      performance += plant.chi(q);
    }
    s.events += m.events.size();
    s.waits += m.waits;
    s.mission_time += m.duration;
    count_outcome(s, m.outcome);
    sum += performance;
    s.performance.push_back(performance);
    s.cumulative.push_back(sum);
  }
  s.robots_lost = s.destroyed + s.stranded;
  return s;
}

double closed_loop_mu_initial(const automaton& costed_plant, const supervisor& s, convention c) {
  closed_loop cl = apply(costed_plant, s, c);
  if (cl.loop.initial() == no_state)
    throw model_error("the closed loop has no initial state (the supervisor is empty)");
  return measure(cl.loop).mu[cl.loop.initial()];
}

contender null_contender(const automaton& costed_plant, std::string name) {
  contender c;
  c.name = name;
  c.make = [name] { return std::make_unique<uniform_policy>(name); };
  if (costed_plant.has_costs() && costed_plant.initial() != no_state)
    c.mu_initial = measure(costed_plant).mu[costed_plant.initial()];
  return c;
}

contender supervisor_contender(const simulator& sim, const automaton& costed_plant,
                               const supervisor& s, std::string name, convention conv) {
  contender c;
  c.name = name;
  const simulator* simp = &sim;
  c.make = [simp, s, name] { return make_policy(simp->plant(), simp->events(), s, name); };
  if (costed_plant.has_costs()) c.mu_initial = closed_loop_mu_initial(costed_plant, s, conv);
  return c;
}

evaluation evaluate_supervisors(const simulator& sim, const std::vector<contender>& contenders,
                                const evaluation_options& options) {
  const auto t0 = std::chrono::steady_clock::now();
  evaluation ev;
  ev.missions = options.missions;
  ev.seed = options.seed;
  for (const contender& c : contenders) {
    std::unique_ptr<decision_policy> p = c.make();
    run_options ro;
    ro.missions = options.missions;
    ro.seed = options.seed;
    run_result r = sim.run(*p, ro);
    mission_statistics row = summarize(sim, r);
    row.name = c.name;
    row.mu_initial = c.mu_initial;
    ev.rows.push_back(std::move(row));
    ev.runs.push_back(std::move(r));
  }
  ev.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return ev;
}

identification identify_by_simulation(const simulator& sim, std::size_t missions,
                                      std::uint64_t seed, const identify_options& options) {
  uniform_policy open_plant;
  run_options ro;
  ro.missions = missions;
  ro.seed = seed;
  const run_result r = sim.run(open_plant, ro);
  std::vector<mission_trace> traces;
  traces.reserve(r.missions.size());
  for (const mission_result& m : r.missions) {
    mission_trace t;
    t.line = static_cast<int>(traces.size() + 1);
    for (event_id e : m.events) t.events.push_back(sim.events().name(e));
    traces.push_back(std::move(t));
  }
  identify_options o = options;
  o.restart_each_line = false;
  return identify(sim.plant(), traces, o);
}

std::string table_text(const evaluation& ev) {
  struct line {
    std::string label;
    std::function<std::string(const mission_statistics&)> cell;
  };
  const std::vector<line> lines = {
      {"proceed to supply / units found",
       [](const auto& r) { return fmt::format("{}/{}", r.proceed_to_supply, r.units_found); }},
      {"  proceed ratio",
       [](const auto& r) { return fmt::format("{:.2f}%", 100.0 * r.proceed_ratio()); }},
      {"finish supply", [](const auto& r) { return fmt::format("{}", r.finish_supply); }},
      {"win / fight", [](const auto& r) { return fmt::format("{}/{}", r.wins, r.fights); }},
      {"robots lost (fight+battery)",
       [](const auto& r) {
         return fmt::format("{} ({}+{})", r.robots_lost, r.destroyed, r.stranded);
       }},
      {"mu(initial)",
       [](const auto& r) {
         return r.mu_initial ? fmt::format("{:.4f}", *r.mu_initial) : std::string("-");
       }},
      {"cumulative performance",
       [](const auto& r) { return fmt::format("{:.2f}", r.cumulative_performance()); }},
      {"returned / aborts",
       [](const auto& r) { return fmt::format("{}/{}", r.returned, r.aborts); }},
      {"unmodelled events", [](const auto& r) { return fmt::format("{}", r.unmodelled); }},
  };
  std::size_t label_width = 0;
  for (const auto& l : lines) label_width = std::max(label_width, l.label.size());
  std::vector<std::size_t> width;
  for (const auto& r : ev.rows) {
    std::size_t w = r.name.size();
    for (const auto& l : lines) w = std::max(w, l.cell(r).size());
    width.push_back(w);
  }
  std::string out =
      fmt::format("{:<{}}", fmt::format("{} missions, seed {}", ev.missions, ev.seed), label_width);
  for (std::size_t i = 0; i < ev.rows.size(); ++i)
    out += fmt::format("  {:>{}}", ev.rows[i].name, width[i]);
  out += '\n';
  for (const auto& l : lines) {
    out += fmt::format("{:<{}}", l.label, label_width);
    for (std::size_t i = 0; i < ev.rows.size(); ++i)
      out += fmt::format("  {:>{}}", l.cell(ev.rows[i]), width[i]);
    out += '\n';
  }
  return out;
}

std::string cumulative_csv(const evaluation& ev) {
  std::string out = "mission";
  for (const auto& r : ev.rows) out += "," + r.name;
  out += '\n';
  for (std::size_t i = 0; i < ev.missions; ++i) {
    out += fmt::format("{}", i + 1);
    for (const auto& r : ev.rows)
      out += i < r.cumulative.size() ? fmt::format(",{}", r.cumulative[i]) : std::string(",");
    out += '\n';
  }
  return out;
}

}  // namespace musel
