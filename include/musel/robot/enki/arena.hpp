#pragma once
/// The arena scenario of the physical test bed (docs/arena-format.md): the geometry of a
/// battlefield simulated in Enki (walls, obstacles, the base, two friendly units and an
/// enemy), the robot's body and sensors, and the continuous processes the robot lives with
/// (a battery drained by motion and activity, a gripper that can fail, supplies that take time
/// in contact and can fail, fights resolved by hits that depend on the battery). Like the
/// abstract scenario (musel/robot/scenario/scenario.hpp) it describes the world, never the model:
/// there is no event cost or event probability anywhere; the world decides what happens.
///
/// Units: centimetres, seconds, degrees in the file (radians in memory), battery levels as
/// fractions of a full charge. The origin is the arena's lower-left corner, y points up.
#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "musel/robot/scenario/scenario.hpp"

namespace musel {

/// A point in the arena (cm).
struct vec2 {
  double x = 0.0;
  double y = 0.0;
};

/// A colour, each channel in [0, 1].
struct arena_colour {
  double r = 0.5;
  double g = 0.5;
  double b = 0.5;
};

/// A static rectangular obstacle (an interior wall or a box).
struct arena_box {
  std::string name;
  vec2 center;
  double width = 10.0;   ///< along x before rotation (cm)
  double height = 10.0;  ///< along y before rotation (cm)
  double angle = 0.0;    ///< rotation (rad, counter-clockwise)
};

/// A friendly unit: a static cylinder the robot must touch to supply.
struct arena_unit {
  vec2 position;
  double radius = 15.0;
  arena_colour colour;
  double supply_time = 20.0;  ///< seconds in contact to finish a supply
};

/// The robot (Pioneer-like differential drive).
/// The default distance sensors: seven rays at -90, -50, -25, 0, 25, 50 and 90 degrees.
std::vector<double> default_sensor_angles();

struct arena_robot {
  double radius = 22.0;
  double wheel_base = 33.0;  ///< distance between the wheels (cm)
  double max_speed = 40.0;   ///< per wheel (cm/s)
  /// Distance sensors: ray directions relative to the heading (rad, counter-clockwise),
  /// their range from the robot's rim (cm) and the standard deviation of their noise (cm).
  std::vector<double> sensor_angles = default_sensor_angles();
  double sensor_range = 60.0;
  double sensor_noise = 1.0;
  /// Colour detector: sees units and the enemy (rim to rim) within this range, in line of
  /// sight (obstacles hide them), all around the robot.
  double detector_range = 90.0;
  /// Mean time between the random turns of the search (s).
  double turn_interval = 10.0;
};

/// The enemy: a differential-drive robot that wanders near its post and pursues the robot
/// when it sees it near the post.
struct arena_enemy {
  vec2 post;
  double radius = 22.0;
  arena_colour colour{0.85, 0.1, 0.1};
  double max_speed = 25.0;      ///< slower than the robot, so avoiding works
  double sight_range = 150.0;   ///< sees the robot (rim to rim, in line of sight)
  double wander_radius = 90.0;  ///< wanders around the post
  double leash = 260.0;         ///< pursues only while the robot is this close to the post
};

/// Battery: drained per cm the wheels drive and per second of each activity (indexed by
/// musel::activity); it reports medium, low and dead when it crosses those levels.
struct arena_battery {
  double per_cm = 0.00006;
  double per_second[num_activities] = {0.0004, 0.0025, 0.012, 0.0004, 0.0004};
  double medium = 0.6;
  double low = 0.3;
  double dead = 0.05;
};

struct arena_supply {
  /// Rate (per second in contact) at which the unit drops the supply and it fails.
  double fail_rate = 0.008;
  /// Rim-to-rim distance that counts as contact (cm).
  double contact = 4.0;
  /// A supply whose unit is not reached within this time fails (s).
  double approach_timeout = 40.0;
};

/// Fights: in contact (rim to rim within `contact`), each side lands hits at random (a
/// Poisson process per second); a hit takes `damage` off the other side's health (both start
/// at 1). The robot's hit rate is linear in its battery level, from `robot_hits_empty` at 0
/// to `robot_hits_full` at 1. The first health at 0 ends the fight.
struct arena_fight {
  double robot_hits_full = 0.7;
  double robot_hits_empty = 0.1;
  double enemy_hits = 0.3;
  double robot_damage = 0.2;  ///< per hit of the robot, off the enemy's health
  double enemy_damage = 0.2;  ///< per hit of the enemy, off the robot's health
  double contact = 6.0;
};

/// The scenario of the physical test bed.
struct arena_scenario {
  std::string name;
  std::string source;  ///< the file it came from

  double width = 1000.0;  ///< the arena's outer walls (cm)
  double height = 700.0;
  std::vector<arena_box> obstacles;

  vec2 base{110.0, 110.0};
  double base_radius = 60.0;

  arena_unit blue{{150.0, 620.0}, 15.0, {0.1, 0.3, 0.95}, 20.0};
  arena_unit pink{{890.0, 100.0}, 15.0, {1.0, 0.45, 0.75}, 30.0};
  arena_enemy enemy{{500.0, 420.0}};
  arena_robot robot;
  arena_battery battery;
  double gripper_fault_rate = 0.001;  ///< faults per second away from the base
  arena_supply supply;
  arena_fight fight;

  double max_mission_time = 1800.0;   ///< s; a mission still running then is cut off (timeout)
  double control_rate = 10.0;         ///< control steps per second
  unsigned physics_oversampling = 2;  ///< Enki physics steps per control step

  scenario_events events;

  /// None: the arena stays as written for every mission. Otherwise missions from
  /// change->after_mission on run changed(*this) (docs/arena-format.md, "change"); its
  /// fields are those of scalable_arena_fields().
  std::optional<scenario_change> change;

  /// 1 / control_rate.
  double control_period() const { return 1.0 / control_rate; }
};

/// The fields an arena's change may scale, by the names `change.scale` uses:
/// gripper_fault_rate, supply_fail_rate, robot_hits_full, robot_hits_empty, enemy_hits,
/// robot_damage, enemy_damage (both at most 1 after scaling), enemy_max_speed,
/// enemy_sight_range and enemy_leash. The geometry never changes.
const std::vector<std::string>& scalable_arena_fields();

/// The arena after its change: every scaled field multiplied by its factor, `change` removed
/// (an arena without a change comes back as it is). Throws model_error for an unknown field,
/// a factor that is not finite and > 0, or a changed arena that is invalid.
arena_scenario changed(const arena_scenario& s);

/// The world of mission `index`: `s` before its change (or without one), else `after`
/// (changed(s), computed once by the caller).
inline const arena_scenario& at_mission(const arena_scenario& s, const arena_scenario& after,
                                        std::size_t index) {
  return s.change && index >= s.change->after_mission ? after : s;
}

/// Distance from p to the box (0 inside it).
double distance_to_box(const arena_box& b, vec2 p);

/// Checks ranges and consistency (bodies inside the arena and clear of each other and of the
/// obstacles, thresholds in order, positive sizes, and a change: after_mission ≥ 1, known
/// fields named once, finite factors > 0, a valid changed arena); throws model_error naming
/// the field.
void validate(const arena_scenario& s);

/// Parses an arena scenario (YAML, docs/arena-format.md). Throws parse_error with
/// file:line:column diagnostics for unknown keys (with a "did you mean" hint), wrong types and
/// values out of range.
///
///     arena_scenario a = read_arena_scenario("examples/robot/arena.yaml");
arena_scenario parse_arena_scenario_yaml(const std::string& text, const std::string& source);
arena_scenario read_arena_scenario(const std::filesystem::path& file);

}  // namespace musel
