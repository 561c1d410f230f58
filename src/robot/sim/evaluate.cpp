// Table III and Figure 5: supervisors run over the same simulated missions.
#include "musel/robot/sim/evaluate.hpp"
#include "musel/robot/sim/engine.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>

#include "musel/error.hpp"
#include "musel/measure/measure.hpp"
#include "util/text.hpp"
#include "util/timer.hpp"

namespace musel {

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
  ev.seconds = detail::seconds_since(t0);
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

nlohmann::json unmodelled_to_json(const simulator& sim, const run_result& r) {
  nlohmann::json un = nlohmann::json::array();
  for (const auto& u : r.unmodelled)
    un.push_back({{"state", sim.plant().state_name(u.state)},
                  {"event", sim.events().name(u.event)},
                  {"count", u.count}});
  return un;
}

std::string unmodelled_text(const simulator& sim, const run_result& r) {
  if (r.unmodelled.empty()) return {};
  std::string out =
      fmt::format("unmodelled events in run '{}' (the model's state stayed):\n", r.policy);
  for (const auto& u : r.unmodelled)
    out += fmt::format("  {:>8}  {} at {}\n", u.count, sim.events().name(u.event),
                       sim.plant().state_name(u.state));
  return out;
}

std::string table_text(const evaluation& ev) {
  std::vector<std::string> header = {fmt::format("{} missions, seed {}", ev.missions, ev.seed)};
  for (const auto& r : ev.rows) header.push_back(r.name);
  return detail::text_table(header, table3_rows(ev.rows));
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

namespace musel {

identification simulator_engine::identify(std::size_t missions, std::uint64_t seed,
                                          const identify_options& options) {
  return identify_by_simulation(sim_, missions, seed, options);
}

evaluation simulator_engine::evaluate(const std::vector<engine_contender>& contenders,
                                      const automaton& costed_plant,
                                      const evaluation_options& options) {
  std::vector<contender> cs;
  for (const engine_contender& c : contenders)
    cs.push_back(c.sup ? supervisor_contender(sim_, costed_plant, *c.sup, c.name, c.conv)
                       : null_contender(costed_plant, c.name));
  return evaluate_supervisors(sim_, cs, options);
}

}  // namespace musel
