// The mission simulator: an event-driven timed process over a continuous battery.
#include "musel/robot/sim/simulator.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <random>

#include "musel/error.hpp"
#include "util/random.hpp"
#include "util/timer.hpp"

namespace musel {

namespace {

// The events the simulated robot reports or accepts, as indices into simulator::id_.
enum role : std::size_t {
  r_start,
  r_search,
  r_find_blue,
  r_find_pink,
  r_find_enemy,
  r_proceed,
  r_ignore_unit,
  r_fight,
  r_avoid,
  r_finish,
  r_fail,
  r_win,
  r_lose,
  r_medium,
  r_low,
  r_dead,
  r_fault,
  r_abort,
  r_return,
  r_ignore_anomaly,
  r_return_ok,
  r_count
};

struct role_info {
  std::string scenario_events::*name;
  bool controllable;
};

const role_info roles[r_count] = {
    {&scenario_events::start_mission, false},       {&scenario_events::search, true},
    {&scenario_events::find_blue_unit, false},      {&scenario_events::find_pink_unit, false},
    {&scenario_events::find_enemy, false},          {&scenario_events::proceed_to_supply, true},
    {&scenario_events::ignore_unit, true},          {&scenario_events::fight_enemy, true},
    {&scenario_events::avoid_enemy, true},          {&scenario_events::finish_supply, false},
    {&scenario_events::fail_supply, false},         {&scenario_events::win_fight, false},
    {&scenario_events::lose_fight, false},          {&scenario_events::battery_medium, false},
    {&scenario_events::battery_low, false},         {&scenario_events::battery_dead, false},
    {&scenario_events::gripper_fault, false},       {&scenario_events::abort_mission, true},
    {&scenario_events::return_to_base, true},       {&scenario_events::ignore_anomaly, true},
    {&scenario_events::return_successfully, false},
};

// Independent random streams of one mission: the world's processes each have their own, and
// decisions another, so that two policies see the same world as far as their choices allow.
enum stream : std::uint64_t { s_search = 1, s_supply, s_fight, s_gripper, s_return, s_decide };

constexpr double inf = std::numeric_limits<double>::infinity();

using detail::exponential;
using detail::uniform01;

double gamma(std::mt19937_64& g, const duration_law& law) {
  return detail::gamma(g, law.mean, law.shape);
}

}  // namespace

simulator::simulator(scenario world, automaton plant)
    : world_(std::move(world)), plant_(std::move(plant)) {
  validate(world_);
  after_ = changed(world_);
  if (plant_.initial() == no_state) throw model_error("simulator: the plant has no initial state");
  events_ = std::make_shared<event_table>(plant_.events());
  id_.resize(r_count);
  for (std::size_t r = 0; r < r_count; ++r) {
    const std::string& name = world_.events.*(roles[r].name);
    if (auto e = events_->find(name)) {
      if (events_->controllable(*e) != roles[r].controllable) {
        throw model_error(
            fmt::format("simulator: event '{}' is {} in the plant, but the robot {} it", name,
                        events_->controllable(*e) ? "controllable" : "uncontrollable",
                        roles[r].controllable ? "takes it as a command (it must be controllable)"
                                              : "reports it (it must be uncontrollable)"));
      }
      id_[r] = *e;
    } else {
      id_[r] = events_->add(name, roles[r].controllable);
    }
  }
}

mission_result simulator::run_mission(decision_policy& p, std::size_t index, std::uint64_t seed,
                                      state_id& des) const {
  const scenario& w = world_at(index);
  std::mt19937_64 g_search(stream_seed(seed, index, s_search));
  std::mt19937_64 g_supply(stream_seed(seed, index, s_supply));
  std::mt19937_64 g_fight(stream_seed(seed, index, s_fight));
  std::mt19937_64 g_gripper(stream_seed(seed, index, s_gripper));
  std::mt19937_64 g_return(stream_seed(seed, index, s_return));
  std::mt19937_64 g_decide(stream_seed(seed, index, s_decide));

  mission_result m;
  m.index = index;
  double t = 0.0;
  double battery = 1.0;
  bool gripper_ok = true;
  const double fault_time = exponential(g_gripper, w.gripper_fault_rate);
  const double levels[3] = {w.medium_level, w.low_level, w.dead_level};
  const role level_event[3] = {r_medium, r_low, r_dead};
  std::size_t next_level = 0;
  double search_clock = 0.0;
  double next_find[3] = {exponential(g_search, w.blue_unit_rate),
                         exponential(g_search, w.pink_unit_rate),
                         exponential(g_search, w.enemy_rate)};
  const role find_event[3] = {r_find_blue, r_find_pink, r_find_enemy};
  const double find_rate[3] = {w.blue_unit_rate, w.pink_unit_rate, w.enemy_rate};

  activity act = activity::searching;
  double remaining = 0.0;  // of the current supply, fight or return trip
  bool ended = false;

  // What the robot was doing when an anomaly interrupted it (resumed on ignore_anomaly).
  activity interrupted = activity::searching;
  bool pending = false;  // a decision the policy answered with nothing: the robot waits
  std::vector<event_id> pending_offered;
  std::vector<event_id> defined;

  auto emit = [&](event_id e, bool decided) {
    observed_step st;
    st.mission = index;
    st.time = t;
    st.from = des;
    st.event = e;
    st.decided = decided;
    const state_id to = e < plant_.events().size() ? plant_.next(des, e) : no_state;
    st.modelled = to != no_state;
    st.to = st.modelled ? to : des;
    if (st.modelled) {
      m.performance += plant_.chi(to);
    } else {
      ++m.unmodelled;
    }
    des = st.to;
    m.events.push_back(e);
    m.states.push_back(des);
    m.modelled.push_back(st.modelled ? 1 : 0);
    p.observe(st);
  };

  auto start = [&](activity a) {
    act = a;
    switch (a) {
      case activity::fighting:
        remaining = gamma(g_fight, w.fight);
        break;
      case activity::returning:
        remaining = gamma(g_return, w.return_trip);
        break;
      default:
        break;
    }
  };

  bool supplying_blue = true;
  // Asks the policy; applies the chosen command, or leaves the robot waiting.
  auto resolve = [&](std::vector<event_id> offered) {
    defined.clear();
    for (event_id e : offered)
      if (e < plant_.events().size() && plant_.next(des, e) != no_state) defined.push_back(e);
    decision d;
    d.mission = index;
    d.time = t;
    d.plant_state = des;
    d.offered = offered;
    d.defined = defined;
    ++m.decisions;
    std::optional<event_id> c = p.choose(d, g_decide);
    if (c && std::find(offered.begin(), offered.end(), *c) == offered.end()) {
      throw model_error(fmt::format(
          "policy '{}' chose {}, which the robot did not offer", p.name(),
          *c < events_->size() ? "'" + events_->name(*c) + "'" : fmt::format("event id {}", *c)));
    }
    if (!c) {
      ++m.waits;
      if (!pending && act != activity::waiting) interrupted = act;
      pending = true;
      pending_offered = std::move(offered);
      act = activity::waiting;
      return;
    }
    pending = false;
    emit(*c, true);
    const event_id e = *c;
    if (e == id_[r_proceed]) {
      act = activity::supplying;
      remaining = gamma(g_supply, supplying_blue ? w.supply_blue : w.supply_pink);
    } else if (e == id_[r_ignore_unit] || e == id_[r_avoid] || e == id_[r_search]) {
      act = activity::searching;
    } else if (e == id_[r_fight]) {
      start(activity::fighting);
    } else if (e == id_[r_abort] || e == id_[r_return]) {
      start(activity::returning);
    } else if (e == id_[r_ignore_anomaly]) {
      act = interrupted;
    }
  };

  auto on_anomaly = [&]() {
    if (pending) {
      resolve(pending_offered);
    } else if (act == activity::searching || act == activity::supplying ||
               act == activity::fighting) {
      interrupted = act;
      resolve({id_[r_abort], id_[r_ignore_anomaly]});
    }
  };

  p.start_mission(index);
  if (plant_.next(des, id_[r_start]) == no_state &&
      plant_.next(plant_.initial(), id_[r_start]) != no_state) {
    des = plant_.initial();
    m.resynced = true;
  }
  emit(id_[r_start], false);

  while (!ended) {
    if (m.events.size() >= w.max_mission_events || t >= w.max_mission_time) {
      m.outcome = mission_outcome::timeout;
      break;
    }
    const double rate = w.drain[static_cast<std::size_t>(act)];
    const double dt_battery =
        next_level < 3 && rate > 0.0 ? std::max(0.0, battery - levels[next_level]) / rate : inf;
    const double dt_fault = gripper_ok ? std::max(0.0, fault_time - t) : inf;
    double dt_act = inf;
    std::size_t found = 0;
    if (act == activity::searching) {
      for (std::size_t i = 0; i < 3; ++i) {
        if (next_find[i] - search_clock < dt_act) {
          dt_act = next_find[i] - search_clock;
          found = i;
        }
      }
      dt_act = std::max(0.0, dt_act);
    } else if (act == activity::supplying || act == activity::fighting ||
               act == activity::returning) {
      dt_act = std::max(0.0, remaining);
    }
    const double dt_end = w.max_mission_time - t;
    const double dt = std::min({dt_battery, dt_fault, dt_act, dt_end});

    t += dt;
    battery -= rate * dt;
    if (act == activity::searching) search_clock += dt;
    if (act == activity::supplying || act == activity::fighting || act == activity::returning)
      remaining -= dt;

    if (dt == dt_battery) {
      battery = levels[next_level];
      const role r = level_event[next_level++];
      emit(id_[r], false);
      if (r == r_dead) {
        m.outcome = mission_outcome::stranded;
        ended = true;
      } else {
        on_anomaly();
      }
    } else if (dt == dt_fault) {
      gripper_ok = false;
      emit(id_[r_fault], false);
      on_anomaly();
    } else if (dt == dt_act) {
      switch (act) {
        case activity::searching: {
          emit(id_[find_event[found]], false);
          next_find[found] = search_clock + exponential(g_search, find_rate[found]);
          if (found == 2) {
            resolve({id_[r_fight], id_[r_avoid]});
          } else {
            supplying_blue = found == 0;
            resolve({id_[r_proceed], id_[r_ignore_unit]});
          }
          break;
        }
        case activity::supplying: {
          const bool success = uniform01(g_supply) < w.supply_success && gripper_ok;
          emit(id_[success ? r_finish : r_fail], false);
          resolve({id_[r_search], id_[r_return]});
          break;
        }
        case activity::fighting: {
          const bool win = uniform01(g_fight) < w.win_probability(battery);
          if (win) {
            emit(id_[r_win], false);
            resolve({id_[r_search], id_[r_return]});
          } else {
            emit(id_[r_lose], false);
            m.outcome = mission_outcome::destroyed;
            ended = true;
          }
          break;
        }
        case activity::returning:
          emit(id_[r_return_ok], false);
          m.outcome = mission_outcome::returned;
          ended = true;
          break;
        case activity::waiting:
          break;
      }
    } else {
      m.outcome = mission_outcome::timeout;
      ended = true;
    }
  }
  m.duration = t;
  m.final_battery = battery;
  p.end_mission(index, m.outcome);
  return m;
}

run_result simulator::run(decision_policy& p, const run_options& options) const {
  const auto t0 = std::chrono::steady_clock::now();
  run_result r;
  r.policy = p.name();
  r.seed = options.seed;
  r.missions.reserve(options.missions);
  p.start_run();
  state_id des = plant_.initial();
  std::map<std::pair<state_id, event_id>, std::size_t> unmodelled;
  for (std::size_t i = 0; i < options.missions; ++i) {
    mission_result m = run_mission(p, options.first_mission + i, options.seed, des);
    for (std::size_t k = 0; k < m.events.size(); ++k) {
      if (m.modelled[k]) continue;
      ++unmodelled[{m.states[k], m.events[k]}];
    }
    r.missions.push_back(std::move(m));
  }
  for (const auto& [key, count] : unmodelled)
    r.unmodelled.push_back(unmodelled_count{key.first, key.second, count});
  std::stable_sort(r.unmodelled.begin(), r.unmodelled.end(),
                   [](const auto& a, const auto& b) { return a.count > b.count; });
  r.seconds = detail::seconds_since(t0);
  return r;
}

std::string traces_text(const run_result& r, const event_table& events,
                        const std::vector<std::pair<std::string, std::string>>& header) {
  std::string out;
  for (const auto& [k, v] : header) out += fmt::format("# {}: {}\n", k, v);
  for (const mission_result& m : r.missions) {
    for (std::size_t i = 0; i < m.events.size(); ++i) {
      if (i) out += ' ';
      out += events.name(m.events[i]);
    }
    out += '\n';
  }
  return out;
}

}  // namespace musel
