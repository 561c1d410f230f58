// The continuous control module of the arena robot: control steps of the world, C/D (events
// from what the robot senses) and D/C (behaviours from the DCM's commands), in the event
// grammar of examples/robot/plant.yaml (the same as src/sim/simulator.cpp).
#include "musel/robot/enki/runner.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <thread>

#include "musel/error.hpp"
#include "musel/robot/sim/simulator.hpp"

namespace musel {

namespace {

// What the robot is doing, in the model's terms (G1's activity states).
enum class mode { searching, supplying, fighting, returning, waiting };

activity activity_of(mode m) {
  switch (m) {
    case mode::searching:
      return activity::searching;
    case mode::supplying:
      return activity::supplying;
    case mode::fighting:
      return activity::fighting;
    case mode::returning:
      return activity::returning;
    case mode::waiting:
      return activity::waiting;
  }
  return activity::waiting;
}

// A detected object that was ignored, avoided or failed is not reported again until the
// robot has been this far beyond the detector's range: it must leave and come back.
constexpr double rearm_factor = 1.5;

struct mission_loop {
  const arena_scenario& s;
  const scenario_events& ev;
  dcm_link& link;
  const arena_run_options& options;
  arena_world world;
  arena_mission& m;

  mode current = mode::searching;
  mode interrupted = mode::searching;       // resumed by ignore_anomaly
  arena_object found = arena_object::blue;  // the unit of the last find
  arena_object supplying = arena_object::blue;
  bool avoiding = false;
  bool masked[num_arena_objects] = {false, false, false};
  bool supplied[2] = {false, false};
  std::vector<std::string> pending;  // the offer the DCM answered with nothing
  std::size_t next_level = 0;
  bool fault_reported = false;
  bool ended = false;

  mission_loop(const arena_scenario& sc, dcm_link& l, const arena_run_options& o,
               std::uint64_t seed, std::size_t index, std::shared_ptr<const arena_map> map,
               arena_mission& out)
      : s(sc), ev(sc.events), link(l), options(o), world(sc, seed, index, std::move(map)), m(out) {}

  void send_pose() {
    const pose p = world.robot();
    link.pose(dcm_pose{p.x, p.y, p.angle});
  }

  dcm_reply report(const std::string& event, std::span<const std::string> offer = {}) {
    if (options.report_pose) send_pose();
    dcm_reply r = link.report(event, offer);
    m.events.push_back(event);
    m.event_times.push_back(world.time());
    m.event_poses.push_back(world.robot());
    if (!r.ok) ++m.dcm_errors;
    if (options.on_event) {
      arena_event e;
      e.mission = m.index;
      e.time = world.time();
      e.robot = world.robot();
      e.name = event;
      e.reply = &r;
      options.on_event(e);
    }
    return r;
  }

  void set_mode(mode md) {
    current = md;
    world.set_activity(activity_of(md));
    switch (md) {
      case mode::searching:
        world.set_behaviour(avoiding ? arena_behaviour::avoid : arena_behaviour::search);
        break;
      case mode::supplying:
        world.set_behaviour(arena_behaviour::approach, supplying);
        break;
      case mode::fighting:
        world.set_behaviour(arena_behaviour::fight);
        break;
      case mode::returning:
        world.set_behaviour(arena_behaviour::go_home);
        break;
      case mode::waiting:
        world.set_behaviour(arena_behaviour::wait);
        break;
    }
  }

  // The robot starts the command the DCM decided and reports it.
  void start(const std::string& command) {
    report(command);
    if (command == ev.proceed_to_supply) {
      supplying = found;
      world.start_supply(found);
      avoiding = false;
      set_mode(mode::supplying);
    } else if (command == ev.ignore_unit) {
      masked[static_cast<std::size_t>(found)] = true;
      set_mode(mode::searching);
    } else if (command == ev.fight_enemy) {
      avoiding = false;
      set_mode(mode::fighting);
    } else if (command == ev.avoid_enemy) {
      masked[static_cast<std::size_t>(arena_object::enemy)] = true;
      avoiding = true;
      set_mode(mode::searching);
    } else if (command == ev.search) {
      set_mode(mode::searching);
    } else if (command == ev.abort_mission || command == ev.return_to_base) {
      avoiding = false;
      set_mode(mode::returning);
    } else if (command == ev.ignore_anomaly) {
      set_mode(interrupted);
    }
  }

  // The DCM's answer at a decision point: start its command, or wait for the next event.
  void act_on(const dcm_reply& r, const std::vector<std::string>& offer) {
    if (r.decision && std::find(offer.begin(), offer.end(), *r.decision) != offer.end()) {
      pending.clear();
      start(*r.decision);
      return;
    }
    if (r.decision) ++m.dcm_errors;  // a command the robot did not offer: it cannot start it
    ++m.waits;
    pending = offer;
    set_mode(mode::waiting);
  }

  void decision_point(const std::string& event, std::vector<std::string> offer) {
    ++m.decisions;
    const dcm_reply r = report(event, offer);
    act_on(r, offer);
  }

  void ask_again() {
    ++m.decisions;
    const std::vector<std::string> offer = pending;
    if (options.report_pose) send_pose();
    const dcm_reply r = link.decide(offer);
    if (!r.ok) ++m.dcm_errors;
    act_on(r, offer);
  }

  // Battery and gripper reports: an alert during an activity, noted on the way home; while
  // waiting for a decision, reported and the decision asked again.
  void anomaly(const std::string& event) {
    switch (current) {
      case mode::searching:
      case mode::supplying:
      case mode::fighting:
        interrupted = current;
        decision_point(event, {ev.abort_mission, ev.ignore_anomaly});
        break;
      case mode::returning:
        report(event);
        break;
      case mode::waiting:
        report(event);
        ask_again();
        break;
    }
  }

  void end(mission_outcome o) {
    m.outcome = o;
    ended = true;
    world.set_behaviour(arena_behaviour::wait);
  }

  // Outcomes of the current activity.
  void activity_events() {
    switch (current) {
      case mode::fighting:
        if (world.enemy_defeated()) {
          decision_point(ev.win_fight, {ev.search, ev.return_to_base});
        } else if (world.robot_health() <= 0.0) {
          report(ev.lose_fight);
          end(mission_outcome::destroyed);
        }
        break;
      case mode::supplying:
        if (world.supply_finished()) {
          supplied[static_cast<std::size_t>(supplying)] = true;
          decision_point(ev.finish_supply, {ev.search, ev.return_to_base});
        } else if (world.supply_failed()) {
          masked[static_cast<std::size_t>(supplying)] = true;
          decision_point(ev.fail_supply, {ev.search, ev.return_to_base});
        }
        break;
      case mode::returning:
        if (world.at_base()) {
          report(ev.return_successfully);
          end(mission_outcome::returned);
        }
        break;
      case mode::searching: {
        if (avoiding && world.gap(arena_object::enemy) > rearm_factor * s.robot.detector_range) {
          avoiding = false;
          world.set_behaviour(arena_behaviour::search);
        }
        // The nearest object in sight that is not masked, supplied or defeated.
        int best = -1;
        for (std::size_t k = 0; k < num_arena_objects; ++k) {
          const auto o = static_cast<arena_object>(k);
          if (masked[k] || !world.sees(o) || (k < 2 && supplied[k])) continue;
          if (best < 0 || world.gap(o) < world.gap(static_cast<arena_object>(best)))
            best = static_cast<int>(k);
        }
        if (best < 0) break;
        const auto o = static_cast<arena_object>(best);
        if (o == arena_object::enemy) {
          decision_point(ev.find_enemy, {ev.fight_enemy, ev.avoid_enemy});
        } else {
          found = o;
          decision_point(o == arena_object::blue ? ev.find_blue_unit : ev.find_pink_unit,
                         {ev.proceed_to_supply, ev.ignore_unit});
        }
        break;
      }
      case mode::waiting:
        break;
    }
  }

  void run() {
    const double levels[3] = {s.battery.medium, s.battery.low, s.battery.dead};
    const std::string* level_events[3] = {&ev.battery_medium, &ev.battery_low, &ev.battery_dead};
    const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(s.control_period()));
    auto wake = std::chrono::steady_clock::now();
    const std::size_t probe_steps =
        std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(s.control_rate)));

    report(ev.start_mission);
    set_mode(mode::searching);
    if (options.record_trajectory) {
      m.trajectory.push_back(world.robot());
      m.enemy_trajectory.push_back(world.enemy());
    }
    while (!ended) {
      if (world.time() >= s.max_mission_time - 1e-9) {
        end(mission_outcome::timeout);
        break;
      }
      world.step();
      ++m.control_steps;
      // Between events the robot hears nothing from the DCM: look once per second of mission
      // time whether it is still there, so that a lost DCM stops the motors at once.
      if (m.control_steps % probe_steps == 0 && !link.probe())
        throw dcm_unavailable("the connection to the DCM was closed");
      if (options.record_trajectory) {
        m.trajectory.push_back(world.robot());
        m.enemy_trajectory.push_back(world.enemy());
      }
      // Re-arm the detection of what the robot has left behind.
      for (std::size_t k = 0; k < num_arena_objects; ++k) {
        if (masked[k] &&
            world.gap(static_cast<arena_object>(k)) > rearm_factor * s.robot.detector_range)
          masked[k] = false;
      }

      activity_events();
      while (!ended && next_level < 3 && world.battery() <= levels[next_level]) {
        const std::string& e = *level_events[next_level++];
        if (next_level == 3) {
          report(e);
          end(mission_outcome::stranded);
        } else {
          anomaly(e);
        }
      }
      if (!ended && !world.gripper_ok() && !fault_reported) {
        fault_reported = true;
        anomaly(ev.gripper_fault);
      }

      if (options.on_step) {
        arena_frame f;
        f.mission = m.index;
        f.time = world.time();
        f.robot = world.robot();
        f.enemy = world.enemy();
        f.battery = world.battery();
        f.behaviour = world.behaviour();
        options.on_step(f);
      }
      if (options.real_time) {
        wake += period;
        std::this_thread::sleep_until(wake);
      }
    }
  }
};

}  // namespace

arena_runner::arena_runner(arena_scenario s) : scenario_(std::move(s)) {
  validate(scenario_);
  after_ = changed(scenario_);
  map_ = make_arena_map(scenario_);
}

arena_mission arena_runner::run_mission(dcm_link& dcm, std::size_t index, std::uint64_t seed,
                                        const arena_run_options& options) const {
  arena_mission m;
  m.index = index;
  mission_loop loop(scenario_at(index), dcm, options, seed, index, map_, m);
  try {
    const dcm_reply r = dcm.reset(stream_seed(seed, index, arena_decision_stream));
    if (!r.ok) ++m.dcm_errors;
    loop.run();
  } catch (const dcm_unavailable& e) {
    // Motors off, the mission over; the events so far are kept.
    loop.world.set_behaviour(arena_behaviour::wait);
    m.dcm_lost = true;
    m.dcm_message = e.what();
    m.outcome = mission_outcome::timeout;
  }
  m.duration = loop.world.time();
  m.final_battery = loop.world.battery();
  m.distance = loop.world.odometry();
  return m;
}

nlohmann::json arena_mission_summary_json(const arena_mission& m) {
  return {{"index", m.index},          {"outcome", m.dcm_lost ? "dcm_lost" : to_string(m.outcome)},
          {"duration", m.duration},    {"final_battery", m.final_battery},
          {"events", m.events.size()}, {"dcm_errors", m.dcm_errors}};
}

}  // namespace musel
