#pragma once
/// The physical world of one mission, simulated in Enki (docs/arena-format.md, "The world"):
/// the arena's walls and obstacles, the friendly units, the enemy (a differential-drive robot
/// with its own controller), and the robot with its distance sensors, colour detector,
/// battery, gripper and health. The robot's motors follow the behaviour the continuous
/// control module selects (search, avoid, approach a unit, fight, go home, wait); the world
/// advances one control step at a time and exposes what the robot senses, from which the
/// mission runner (musel/robot/enki/runner.hpp) derives the discrete events.
///
/// Deterministic: all randomness comes from streams seeded by (seed, mission index, stream)
/// (stream_seed of musel/robot/sim/simulator.hpp); Enki's process-wide random generators are never
/// used, so worlds on different threads run independently and reproduce bit for bit.
#include <cstdint>
#include <memory>
#include <span>

#include "musel/robot/enki/arena.hpp"

namespace musel {

/// A robot's pose: position (cm) and heading (rad, counter-clockwise from +x).
struct pose {
  double x = 0.0;
  double y = 0.0;
  double angle = 0.0;
  friend bool operator==(const pose&, const pose&) = default;
};

/// The motor behaviours of the continuous control module.
enum class arena_behaviour {
  wait,      ///< motors off
  search,    ///< explore: obstacle avoidance on the distance sensors plus random turns
  avoid,     ///< turn away from the enemy and drive until it is out of detection range
  approach,  ///< drive to the target unit and stay in contact with it (a supply)
  fight,     ///< drive at the enemy and push against it
  go_home,   ///< follow the shortest path to the base, avoiding what the sensors see
};
/// "wait", "search", ...
std::string to_string(arena_behaviour b);

/// The things the colour detector tells apart.
enum class arena_object { blue, pink, enemy };
inline constexpr std::size_t num_arena_objects = 3;
/// "blue", "pink", "enemy".
std::string to_string(arena_object o);

/// The shortest-path field to the base over the arena's free space (a grid), shared by the
/// worlds of one scenario. Immutable once built.
class arena_map;
/// Builds the map of `s` (10 cm cells; obstacles, units and walls grown by the robot's radius).
/// Cells cut off from the base stay unreachable: a robot there heads straight for the base.
std::shared_ptr<const arena_map> make_arena_map(const arena_scenario& s);

/// One mission's world. Not copyable; not thread-safe (one thread per world), but any number
/// of worlds may run on different threads at once.
///
///     arena_world w(scenario, 7, 0);
///     w.set_behaviour(arena_behaviour::search);
///     while (!w.sees(arena_object::blue)) w.step();
class arena_world {
 public:
  /// The robot at the centre of the base facing +x, battery full, gripper working, the
  /// enemy at its post. `map` may come from make_arena_map(s) to share it between worlds;
  /// null: the world builds its own. Throws model_error for an invalid scenario.
  arena_world(const arena_scenario& s, std::uint64_t seed, std::size_t mission,
              std::shared_ptr<const arena_map> map = nullptr);
  ~arena_world();
  arena_world(const arena_world&) = delete;
  arena_world& operator=(const arena_world&) = delete;

  const arena_scenario& scenario() const noexcept;

  /// Selects the motor behaviour; `target` is the unit to approach (approach only).
  void set_behaviour(arena_behaviour b, arena_object target = arena_object::blue);
  arena_behaviour behaviour() const noexcept;
  arena_object target() const noexcept;
  /// The activity whose per-second battery drain applies (the model's view of what the robot
  /// is doing; set by the runner).
  void set_activity(activity a) noexcept;

  /// One control step: the behaviour's wheel speeds, the enemy's controller, one Enki step of
  /// 1/control_rate s with the scenario's physics oversampling, then the sensors, the battery,
  /// the gripper clock, the supply in progress and the fight's hits.
  void step();

  double time() const noexcept;  ///< s since the mission started
  std::size_t steps() const noexcept;
  pose robot() const noexcept;
  pose enemy() const noexcept;
  double odometry() const noexcept;  ///< cm driven by the wheels (mean of both)
  double battery() const noexcept;
  bool gripper_ok() const noexcept;
  bool at_base() const noexcept;  ///< the robot's centre is inside the base

  /// Distance sensor readings (cm from the rim, sensor_range when nothing is seen, noisy),
  /// in the order of robot.sensor_angles.
  std::span<const double> ranges() const noexcept;
  /// The colour detector: `o` within detector range, in line of sight (and for the enemy,
  /// not defeated), as of the last step.
  bool sees(arena_object o) const noexcept;
  /// Rim-to-rim distance from the robot to `o` (cm; negative when they overlap).
  double gap(arena_object o) const noexcept;

  /// Supply of `unit` (approach behaviour): time in contact so far, and whether it finished
  /// (contact for the unit's supply_time with a working gripper) or failed (the unit dropped
  /// it: a clock at supply.fail_rate per second in contact; a faulty gripper at contact; the
  /// unit not reached within approach_timeout). start_supply restarts the clocks.
  void start_supply(arena_object unit);
  double supply_contact_time() const noexcept;
  bool supply_finished() const noexcept;
  bool supply_failed() const noexcept;

  /// Fight (fight behaviour): health of both sides in [0, 1], hits landed while in contact.
  double robot_health() const noexcept;
  double enemy_health() const noexcept;
  /// The enemy lost a fight: it stops where it is (a wreck, still an obstacle).
  bool enemy_defeated() const noexcept;
  void defeat_enemy() noexcept;

  /// Moves the robot (tests and set-ups); velocities are zeroed.
  void place_robot(const pose& p);
  void place_enemy(const pose& p);

 private:
  struct impl;
  std::unique_ptr<impl> impl_;
};

}  // namespace musel
