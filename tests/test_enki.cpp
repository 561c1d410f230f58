// The Enki test bed: arena files, the world's behaviours in isolation, and whole missions in
// the loop with a DCM (the in-process session_link over examples/robot/plant.yaml).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "musel/dcm/session.hpp"
#include "musel/error.hpp"
#include "musel/io/model_file.hpp"
#include "musel/robot/enki/runner.hpp"
#include "musel/robot/report/snapshot.hpp"

#include "support/models.hpp"
#include "support/robot.hpp"

namespace musel {
namespace {

using namespace fixtures;

dcm& open_plant_dcm() {
  static dcm d(dcm_server_config{.plant = cached_robot_plant(), .decide = decide_mode::uniform});
  return d;
}

std::string error_of(const std::string& file) {
  try {
    read_arena_scenario(test_data_dir("arena") / file);
  } catch (const parse_error& e) {
    std::string m = e.diagnostics().front().str();
    const std::string prefix = test_data_dir("arena").string() + "/";
    if (m.rfind(prefix, 0) == 0) m = m.substr(prefix.size());
    return m;
  }
  ADD_FAILURE() << "no parse_error for " << file;
  return "";
}

// The first diagnostic of parsing `text` as an arena ("no error" if it parses).
std::string message(const std::string& text) {
  try {
    parse_arena_scenario_yaml(text, "t.yaml");
  } catch (const parse_error& e) {
    return e.diagnostics().front().str();
  }
  return std::string("no error");
}

// ---------------------------------------------------------------- scenario files

TEST(EnkiArena, ReadsTheShippedArena) {
  const arena_scenario& s = robot_arena();
  EXPECT_EQ(s.name, "supply-and-combat-arena");
  EXPECT_EQ(s.width, 1000.0);
  EXPECT_EQ(s.height, 700.0);
  ASSERT_EQ(s.obstacles.size(), 5u);
  EXPECT_EQ(s.obstacles[0].name, "wall-west");
  EXPECT_NEAR(s.obstacles[2].angle, 20.0 * std::numbers::pi / 180.0, 1e-12);
  EXPECT_EQ(s.pink.supply_time, 30.0);
  EXPECT_EQ(s.robot.sensor_angles.size(), 7u);
  EXPECT_NEAR(s.robot.sensor_angles.front(), -std::numbers::pi / 2, 1e-12);
  EXPECT_EQ(s.control_rate, 10.0);
  EXPECT_EQ(s.events.find_blue_unit, "find_blue_unit");  // the plant's names by default
  EXPECT_NO_THROW(validate(s));
}

TEST(EnkiArena, LocatedErrors) {
  EXPECT_EQ(error_of("unknown-key.yaml"),
            "unknown-key.yaml:5:3: unknown key 'max_sped' in 'robot' (did you mean 'max_speed'?)");
  EXPECT_EQ(error_of("wrong-type.yaml"),
            "wrong-type.yaml:3:19: base.position must be a number, got 'one hundred'");
  EXPECT_EQ(error_of("out-of-range.yaml"),
            "out-of-range.yaml:3:24: battery.thresholds.medium must be in [0, 1], got 1.5");
  EXPECT_EQ(error_of("bad-point.yaml"),
            "bad-point.yaml:3:9: enemy.post must be a point [x, y] in cm");
  EXPECT_EQ(error_of("overlap.yaml"),
            "overlap.yaml: arena scenario: units.blue overlaps obstacle 'crate'");
}

TEST(EnkiArena, RejectsOtherFiles) {
  EXPECT_EQ(message("musel-scenario: 1\n"),
            "t.yaml:1:1: this is a scenario of the abstract simulator, not an arena (an arena "
            "starts with 'musel-arena: 1'; see docs/arena-format.md)");
  EXPECT_EQ(message("musel-arena: 2\n"),
            "t.yaml:1:14: unsupported arena format version (this musel reads version 1)");
  EXPECT_EQ(message("musel-arena: 1\nmission: {physics_oversampling: 0}\n"),
            "t.yaml:2:33: mission.physics_oversampling must be in [1, 100], got 0");
  EXPECT_EQ(message("musel-arena: 1\nevents: {find_enemy: }\n"),
            "t.yaml:2:22: events.find_enemy must be a single value");
  EXPECT_THROW(read_arena_scenario(test_data_dir("arena") / "missing.yaml"), parse_error);
}

// ---------------------------------------------------------------- behaviours in isolation

double distance(const pose& p, vec2 q) {
  return std::hypot(p.x - q.x, p.y - q.y);
}

TEST(EnkiWorld, GoingHomeReachesTheBaseFromEveryBay) {
  const pose starts[] = {{900, 620, 0.0}, {900, 250, 2.0}, {520, 620, -1.0}, {250, 600, 3.0}};
  for (const pose& p : starts) {
    arena_world w(robot_arena(), 11, 0);
    w.place_robot(p);
    w.place_enemy({980, 680, 0.0});  // out of the way: this is about the walls
    w.set_behaviour(arena_behaviour::go_home);
    w.set_activity(activity::returning);
    while (!w.at_base() && w.time() < 120.0) w.step();
    EXPECT_TRUE(w.at_base()) << "from " << p.x << "," << p.y << " the robot got to " << w.robot().x
                             << "," << w.robot().y;
    EXPECT_LT(w.time(), 60.0);
  }
}

TEST(EnkiWorld, SupplyCompletesAfterItsTimeInContact) {
  arena_scenario s = robot_arena();
  s.supply.fail_rate = 0.0;
  s.gripper_fault_rate = 0.0;
  arena_world w(s, 3, 0);
  w.place_robot({s.blue.position.x + 80, s.blue.position.y - 40, 2.7});
  w.start_supply(arena_object::blue);
  w.set_behaviour(arena_behaviour::approach, arena_object::blue);
  w.set_activity(activity::supplying);
  double first_contact = -1.0;
  while (!w.supply_finished() && !w.supply_failed() && w.time() < 60.0) {
    w.step();
    if (first_contact < 0 && w.supply_contact_time() > 0) first_contact = w.time();
    if (first_contact >= 0) {
      EXPECT_LE(w.gap(arena_object::blue), s.supply.contact);
    }
  }
  ASSERT_TRUE(w.supply_finished());
  EXPECT_GT(first_contact, 0.0);
  EXPECT_NEAR(w.supply_contact_time(), s.blue.supply_time, 1e-9);
  EXPECT_NEAR(w.time() - first_contact, s.blue.supply_time - s.control_period(), 1e-6);
}

TEST(EnkiWorld, AFaultyGripperFailsTheSupplyAtContact) {
  arena_scenario s = robot_arena();
  s.gripper_fault_rate = 1000.0;  // fails at once away from the base
  arena_world w(s, 3, 0);
  w.place_robot({s.blue.position.x + 80, s.blue.position.y - 40, 2.7});
  w.start_supply(arena_object::blue);
  w.set_behaviour(arena_behaviour::approach, arena_object::blue);
  while (!w.supply_finished() && !w.supply_failed() && w.time() < 60.0) w.step();
  EXPECT_FALSE(w.gripper_ok());
  EXPECT_TRUE(w.supply_failed());
  EXPECT_EQ(w.supply_contact_time(), 0.0);
  EXPECT_LE(w.gap(arena_object::blue), s.supply.contact);
}

TEST(EnkiWorld, WaitingStopsTheMotorsAndDrainsOnlyTheWaitingRate) {
  arena_world w(robot_arena(), 5, 0);
  w.place_enemy({980, 680, 0.0});  // a pursuing enemy would push the robot
  w.place_robot({500, 600, 0.3});
  w.set_behaviour(arena_behaviour::search);
  w.set_activity(activity::searching);
  for (int i = 0; i < 20; ++i) w.step();
  EXPECT_GT(w.odometry(), 0.0);
  w.set_behaviour(arena_behaviour::wait);
  w.set_activity(activity::waiting);
  w.step();  // the robot stops at once: the wheels do not slip
  const pose p = w.robot();
  const double b = w.battery(), odo = w.odometry();
  for (int i = 0; i < 50; ++i) w.step();
  EXPECT_NEAR(w.robot().x, p.x, 1e-9);
  EXPECT_NEAR(w.robot().y, p.y, 1e-9);
  EXPECT_EQ(w.odometry(), odo);
  EXPECT_NEAR(b - w.battery(),
              50 * robot_arena().control_period() *
                  robot_arena().battery.per_second[static_cast<int>(activity::waiting)],
              1e-12);
}

TEST(EnkiWorld, TheDetectorNeedsRangeAndLineOfSight) {
  const arena_scenario& s = robot_arena();
  arena_world w(s, 1, 0);
  w.place_enemy({980, 680, 0.0});
  w.place_robot({s.blue.position.x + 60, s.blue.position.y, 0.0});
  EXPECT_TRUE(w.sees(arena_object::blue));
  EXPECT_NEAR(w.gap(arena_object::blue), 60 - s.robot.radius - s.blue.radius, 1e-9);
  w.place_robot({s.blue.position.x + 200, s.blue.position.y, 0.0});
  EXPECT_FALSE(w.sees(arena_object::blue));
  // Behind wall-west (x = 340..360, y < 380): in range of the enemy's post but hidden.
  w.place_enemy({s.obstacles[0].center.x + 40, 200, 0.0});
  w.place_robot({s.obstacles[0].center.x - 45, 200, 0.0});
  EXPECT_LT(w.gap(arena_object::enemy), s.robot.detector_range);
  EXPECT_FALSE(w.sees(arena_object::enemy));
}

// ---------------------------------------------------------------- links for the missions

// A DCM that follows the plant and picks, at every decision, the first of `preferences`
// that is offered and enabled (else the first enabled of the offer).
class scripted_link final : public dcm_link {
 public:
  explicit scripted_link(std::vector<std::string> preferences)
      : preferences_(std::move(preferences)) {}
  dcm_reply reset(std::uint64_t) override {
    state_ = cached_robot_plant().initial();
    return answer({});
  }
  dcm_reply report(std::string_view event, std::span<const std::string> offered) override {
    const auto e = cached_robot_plant().events().find(std::string(event));
    const state_id to = e ? cached_robot_plant().next(state_, *e) : no_state;
    if (to == no_state) {
      dcm_reply r = answer(offered);
      r.ok = false;
      r.error = "impossible_event";
      return r;
    }
    state_ = to;
    return answer(offered);
  }
  dcm_reply decide(std::span<const std::string> offered) override { return answer(offered); }

 private:
  dcm_reply answer(std::span<const std::string> offered) {
    dcm_reply r;
    r.plant_state = state_;
    for (const auto& t : cached_robot_plant().out(state_))
      if (cached_robot_plant().events().controllable(t.event))
        r.enabled.push_back(cached_robot_plant().events().name(t.event));
    auto ok = [&](const std::string& n) {
      return std::find(r.enabled.begin(), r.enabled.end(), n) != r.enabled.end() &&
             (offered.empty() || std::find(offered.begin(), offered.end(), n) != offered.end());
    };
    for (const auto& p : preferences_)
      if (ok(p)) {
        r.decision = p;
        return r;
      }
    for (const auto& n : r.enabled)
      if (ok(n)) {
        r.decision = n;
        return r;
      }
    return r;
  }
  std::vector<std::string> preferences_;
  state_id state_ = 0;
};

// Forwards to another link, and misbehaves on cue.
class faulty_link final : public dcm_link {
 public:
  explicit faulty_link(dcm_link& inner) : inner_(inner) {}
  std::size_t reports = 0;
  std::size_t fail_after = static_cast<std::size_t>(-1);  ///< dcm_unavailable on that report
  std::string refuse;                                     ///< answer ok = false to this event
  std::size_t withhold = 0;  ///< the first `withhold` decisions are withheld
  dcm_reply reset(std::uint64_t seed) override { return inner_.reset(seed); }
  dcm_reply report(std::string_view event, std::span<const std::string> offered) override {
    if (reports == fail_after) throw dcm_unavailable("connection closed");
    ++reports;
    dcm_reply r = inner_.report(event, offered);
    if (event == refuse) {
      r.ok = false;
      r.error = "impossible_event";
    }
    return withheld(std::move(r), offered);
  }
  dcm_reply decide(std::span<const std::string> offered) override {
    return withheld(inner_.decide(offered), offered);
  }

 private:
  dcm_reply withheld(dcm_reply r, std::span<const std::string> offered) {
    if (!offered.empty() && r.decision && withhold > 0) {
      --withhold;
      r.decision.reset();
    }
    return r;
  }
  dcm_link& inner_;
};

// Replays the events through the plant: all must be possible where they happen.
bool accepted_by_plant(const arena_mission& m, std::string* where) {
  state_id q = cached_robot_plant().initial();
  for (std::size_t i = 0; i < m.events.size(); ++i) {
    const auto e = cached_robot_plant().events().find(m.events[i]);
    const state_id to = e ? cached_robot_plant().next(q, *e) : no_state;
    if (to == no_state) {
      *where = "event " + std::to_string(i) + " '" + m.events[i] + "' at " +
               cached_robot_plant().state_name(q);
      return false;
    }
    q = to;
  }
  return true;
}

void expect_same(const arena_mission& a, const arena_mission& b) {
  EXPECT_EQ(a.events, b.events);
  EXPECT_EQ(a.event_times, b.event_times);
  EXPECT_EQ(a.event_poses, b.event_poses);
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_EQ(a.control_steps, b.control_steps);
  EXPECT_EQ(a.final_battery, b.final_battery);
  EXPECT_EQ(a.trajectory, b.trajectory);
}

// ---------------------------------------------------------------- missions

TEST(EnkiMissions, OpenPlantMissionsFollowThePlantModel) {
  arena_runner runner(robot_arena());
  session_link link(open_plant_dcm());
  std::size_t outcomes[4] = {};
  for (std::size_t i = 0; i < 40; ++i) {
    const arena_mission m = runner.run_mission(link, i, 2004);
    std::string where;
    EXPECT_TRUE(accepted_by_plant(m, &where)) << "mission " << i << ": " << where;
    EXPECT_EQ(m.dcm_errors, 0u);
    EXPECT_FALSE(m.dcm_lost);
    ASSERT_FALSE(m.events.empty());
    EXPECT_EQ(m.events.front(), "start_mission");
    EXPECT_EQ(m.events.size(), m.event_times.size());
    EXPECT_TRUE(std::is_sorted(m.event_times.begin(), m.event_times.end()));
    const std::string& last = m.events.back();
    switch (m.outcome) {
      case mission_outcome::returned:
        EXPECT_EQ(last, "return_successfully");
        EXPECT_LE(distance(m.event_poses.back(), robot_arena().base), robot_arena().base_radius);
        break;
      case mission_outcome::destroyed:
        EXPECT_EQ(last, "lose_fight");
        break;
      case mission_outcome::stranded:
        EXPECT_EQ(last, "battery_dead");
        EXPECT_LE(m.final_battery, robot_arena().battery.dead);
        break;
      case mission_outcome::timeout:
        ADD_FAILURE() << "mission " << i << " timed out";
        break;
    }
    EXPECT_NEAR(m.duration, m.control_steps * robot_arena().control_period(), 1e-6);
    ++outcomes[static_cast<int>(m.outcome)];
  }
  EXPECT_GT(outcomes[static_cast<int>(mission_outcome::returned)], 20u);
  EXPECT_GT(outcomes[static_cast<int>(mission_outcome::destroyed)], 0u);
}

// An arena may change after a mission (docs/arena-format.md, "change"): the shipped drift
// arena reads, its change scales what it names, and missions before it are the arena's.
TEST(EnkiArena, TheShippedDriftArenaReadsAndChanges) {
  const arena_scenario d = read_arena_scenario(robot_file("arena-drift.yaml"));
  const arena_scenario& plain = robot_arena();
  ASSERT_TRUE(d.change.has_value());
  EXPECT_EQ(d.change->after_mission, 300u);
  EXPECT_EQ(d.fight.enemy_hits, plain.fight.enemy_hits);
  const arena_scenario after = changed(d);
  EXPECT_FALSE(after.change.has_value());
  for (const auto& [field, factor] : d.change->scale)
    EXPECT_NE(std::find(scalable_arena_fields().begin(), scalable_arena_fields().end(), field),
              scalable_arena_fields().end())
        << field;
  EXPECT_EQ(&at_mission(d, after, 299), &d);
  EXPECT_EQ(&at_mission(d, after, 300), &after);
  EXPECT_FALSE(changed(plain).change.has_value());

  // Mission 0 of the drift arena is mission 0 of the arena as written, bit for bit; the
  // runner switches to the changed arena at the change.
  arena_runner drift(d), as_written(plain);
  EXPECT_EQ(&drift.scenario_at(0), &drift.scenario());
  EXPECT_NE(&drift.scenario_at(300), &drift.scenario());
  session_link a(open_plant_dcm()), b(open_plant_dcm());
  expect_same(drift.run_mission(a, 0, 5), as_written.run_mission(b, 0, 5));
}

TEST(EnkiArena, AChangeIsCheckedLikeTheRest) {
  EXPECT_EQ(message("musel-arena: 1\nchange: {after_mission: 5, scale: {enemy_hit: 2}}\n"),
            "t.yaml:2:36: unknown key 'enemy_hit' in 'change.scale' (did you mean "
            "'enemy_hits'?)");
  EXPECT_EQ(message("musel-arena: 1\nchange: {after_mission: 0, scale: {enemy_hits: 2}}\n"),
            "t.yaml:2:25: change.after_mission must be >= 1");
  EXPECT_EQ(message("musel-arena: 1\nchange: {scale: {enemy_hits: 2}}\n"),
            "t.yaml:2:9: change needs after_mission (the first mission of the changed arena)");
  EXPECT_EQ(message("musel-arena: 1\nchange: {after_mission: 5, scale: {enemy_hits: -1}}\n"),
            "t.yaml:2:48: change.scale.enemy_hits must be a factor > 0");
  const std::string damage =
      message("musel-arena: 1\nchange: {after_mission: 5, scale: {enemy_damage: 6}}\n");
  EXPECT_NE(damage.find("change.scale.enemy_damage: 0.2 x 6 = "), std::string::npos) << damage;
  arena_scenario s = robot_arena();
  s.change =
      scenario_change{.after_mission = 3, .scale = {{"enemy_hits", 2.0}, {"enemy_hits", 3.0}}};
  EXPECT_THROW(validate(s), model_error);
  EXPECT_THROW(arena_runner{s}, model_error);
}

TEST(EnkiMissions, TheSameSeedGivesTheSameMissions) {
  arena_runner runner(robot_arena());
  arena_run_options o;
  o.record_trajectory = true;
  for (std::size_t i = 0; i < 4; ++i) {
    session_link a(open_plant_dcm()), b(open_plant_dcm());
    const arena_mission x = runner.run_mission(a, i, 77, o);
    const arena_mission y = runner.run_mission(b, i, 77, o);
    expect_same(x, y);
    EXPECT_EQ(x.trajectory.size(), x.control_steps + 1);
  }
  session_link c(open_plant_dcm());
  EXPECT_NE(runner.run_mission(c, 0, 77, o).trajectory, runner.run_mission(c, 0, 78, o).trajectory);
}

TEST(EnkiMissions, TwoThreadsGiveTheSameMissionsAsOne) {
  arena_runner runner(robot_arena());
  arena_run_options o;
  o.record_trajectory = true;
  constexpr std::size_t n = 8;
  std::vector<arena_mission> alone(n), together(n);
  {
    session_link link(open_plant_dcm());
    for (std::size_t i = 0; i < n; ++i) alone[i] = runner.run_mission(link, i, 5, o);
  }
  auto worker = [&](std::size_t first) {
    session_link link(open_plant_dcm());
    for (std::size_t i = first; i < n; i += 2) together[i] = runner.run_mission(link, i, 5, o);
  };
  std::thread t1(worker, 0), t2(worker, 1);
  t1.join();
  t2.join();
  for (std::size_t i = 0; i < n; ++i) {
    SCOPED_TRACE("mission " + std::to_string(i));
    expect_same(alone[i], together[i]);
  }
}

TEST(EnkiMissions, BatteryReportsComeOnceEachInOrder) {
  // A robot that never gives up searches until its battery dies.
  scripted_link insistent({"ignore_anomaly", "search", "ignore_unit", "avoid_enemy"});
  arena_runner runner(robot_arena());
  const arena_mission m = runner.run_mission(insistent, 0, 9);
  EXPECT_EQ(m.outcome, mission_outcome::stranded);
  EXPECT_EQ(m.dcm_errors, 0u);
  std::vector<std::string> battery;
  for (const auto& e : m.events)
    if (e.rfind("battery_", 0) == 0) battery.push_back(e);
  EXPECT_EQ(battery, (std::vector<std::string>{"battery_medium", "battery_low", "battery_dead"}));
  EXPECT_EQ(std::count(m.events.begin(), m.events.end(), "gripper_fault"), 1);
  std::string where;
  EXPECT_TRUE(accepted_by_plant(m, &where)) << where;
}

TEST(EnkiMissions, AnIgnoredUnitIsNotReportedAgainBeforeTheRobotLeavesIt) {
  scripted_link ignorer({"ignore_unit", "avoid_enemy", "ignore_anomaly", "search"});
  arena_runner runner(robot_arena());
  arena_run_options o;
  o.record_trajectory = true;
  const arena_scenario& s = robot_arena();
  std::size_t finds = 0;
  for (std::size_t i = 0; i < 3; ++i) {
    const arena_mission m = runner.run_mission(ignorer, i, 21, o);
    const std::pair<const char*, const arena_unit*> units[] = {{"find_blue_unit", &s.blue},
                                                               {"find_pink_unit", &s.pink}};
    for (const auto& [name, unit] : units) {
      double previous = -1.0;
      for (std::size_t k = 0; k < m.events.size(); ++k) {
        if (m.events[k] != name) continue;
        ++finds;
        if (previous >= 0) {
          // Somewhere between the two reports the robot was beyond 1.5 x the detector range.
          const auto a = static_cast<std::size_t>(std::lround(previous / s.control_period()));
          const auto b =
              static_cast<std::size_t>(std::lround(m.event_times[k] / s.control_period()));
          double farthest = 0.0;
          for (std::size_t j = a; j <= b && j < m.trajectory.size(); ++j)
            farthest = std::max(farthest, distance(m.trajectory[j], unit->position) -
                                              s.robot.radius - unit->radius);
          EXPECT_GT(farthest, 1.5 * s.robot.detector_range) << name << " in mission " << i;
        }
        previous = m.event_times[k];
      }
    }
  }
  EXPECT_GT(finds, 2u);
}

TEST(EnkiMissions, ALostDcmStopsTheRobotAndKeepsTheEvents) {
  arena_runner runner(robot_arena());
  session_link full(open_plant_dcm());
  const arena_mission whole = runner.run_mission(full, 3, 2004);
  ASSERT_GT(whole.events.size(), 4u);
  session_link inner(open_plant_dcm());
  faulty_link cut(inner);
  cut.fail_after = 4;
  arena_run_options o;
  std::size_t steps_after = 0;
  o.on_step = [&](const arena_frame&) { ++steps_after; };
  const arena_mission m = runner.run_mission(cut, 3, 2004, o);
  EXPECT_TRUE(m.dcm_lost);
  EXPECT_EQ(m.dcm_message, "connection closed");
  EXPECT_EQ(m.outcome, mission_outcome::timeout);
  EXPECT_EQ(m.events, std::vector<std::string>(whole.events.begin(), whole.events.begin() + 4));
  EXPECT_EQ(steps_after, m.control_steps - 1);  // the last step ended in the failed report
  EXPECT_LT(m.duration, whole.duration);
}

TEST(EnkiMissions, RefusedEventsAreCountedAndKept) {
  arena_runner runner(robot_arena());
  std::size_t refused = 0, with_fault = 0;
  for (std::size_t i = 0; i < 6; ++i) {
    session_link inner(open_plant_dcm());
    faulty_link link(inner);
    link.refuse = "gripper_fault";
    const arena_mission m = runner.run_mission(link, i, 2004);
    const auto faults =
        static_cast<std::size_t>(std::count(m.events.begin(), m.events.end(), "gripper_fault"));
    EXPECT_EQ(m.dcm_errors, faults);
    refused += m.dcm_errors;
    with_fault += faults > 0;
    EXPECT_NE(m.outcome, mission_outcome::timeout);
  }
  EXPECT_GT(with_fault, 0u) << "no gripper fault in these missions: pick others";
  EXPECT_GT(refused, 0u);
}

TEST(EnkiMissions, WithoutADecisionTheRobotWaitsAndAsksAgain) {
  arena_runner runner(robot_arena());
  session_link inner(open_plant_dcm());
  faulty_link link(inner);
  link.withhold = 1;  // the first decision point gets no command
  arena_run_options o;
  std::vector<std::pair<double, arena_behaviour>> frames;
  o.on_step = [&](const arena_frame& f) { frames.emplace_back(f.time, f.behaviour); };
  const arena_mission m = runner.run_mission(link, 0, 2004, o);
  EXPECT_GE(m.waits, 1u);
  ASSERT_GE(m.events.size(), 4u);
  // Motors off from the first decision point to the next event (a battery or gripper
  // report, refused by the DCM: the model is in a decision state), then asked again.
  const double from = m.event_times[1], to = m.event_times[2];
  EXPECT_GT(to, from + 1.0);
  std::size_t waiting = 0;
  for (const auto& [t, b] : frames) {
    if (t >= from - 1e-9 && t < to - 1e-9) {
      EXPECT_EQ(b, arena_behaviour::wait) << "at " << t;
      ++waiting;
    }
  }
  EXPECT_GT(waiting, 10u);
  EXPECT_GE(m.dcm_errors, 1u);
  EXPECT_TRUE(m.events[2].rfind("battery_", 0) == 0 || m.events[2] == "gripper_fault")
      << m.events[2];
  // Asked again, the DCM answered the pending offer: the robot started that command.
  const auto e = cached_robot_plant().events().find(m.events[3]);
  ASSERT_TRUE(e.has_value());
  EXPECT_TRUE(cached_robot_plant().events().controllable(*e)) << m.events[3];
}

TEST(EnkiMissions, SnapshotIsAPng) {
  arena_runner runner(robot_arena());
  session_link link(open_plant_dcm());
  arena_run_options o;
  o.record_trajectory = true;
  const arena_mission m = runner.run_mission(link, 1, 2004, o);
  const std::filesystem::path png = scratch_dir() / "snapshot.png";
  std::filesystem::remove(png);
  EXPECT_THROW(write_snapshot_png(robot_arena(), m, png, "/nonexistent/gnuplot"),
               std::runtime_error);
  EXPECT_FALSE(std::filesystem::exists(png));
  write_snapshot_png(robot_arena(), m, png);
  std::ifstream in(png, std::ios::binary);
  char magic[8] = {};
  in.read(magic, 8);
  EXPECT_EQ(std::string(magic + 1, 3), "PNG");
  EXPECT_GT(std::filesystem::file_size(png), 10000u);
}

}  // namespace
}  // namespace musel
