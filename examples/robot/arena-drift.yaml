# The battlefield of Section V of the paper as a physical arena, simulated in Enki
# (docs/arena-format.md). Two interior walls make three bays: the base in the first, the blue
# unit and the enemy's post in the second, the pink unit (farther away) in the third. The
# robot knows none of these positions: it finds them by exploring. No event probability
# appears here; the missions' events come from the physics.
musel-arena: 1
name: supply-and-combat-arena

arena:
  size: [1000, 700]              # cm (10 m x 7 m), walls all round
  obstacles:
    - {name: wall-west, center: [350, 190], size: [20, 380]}
    - {name: wall-east, center: [650, 510], size: [20, 380]}
    - {name: crate-1, center: [190, 470], size: [70, 70], angle: 20}
    - {name: crate-2, center: [500, 140], size: [90, 40]}
    - {name: crate-3, center: [830, 420], size: [60, 60], angle: 45}

base: {position: [110, 110], radius: 60}

units:
  blue: {position: [150, 620], radius: 15, colour: [0.1, 0.3, 0.95], supply_time: 20}
  pink: {position: [890, 100], radius: 15, colour: [1.0, 0.45, 0.75], supply_time: 30}

enemy:
  post: [500, 420]
  radius: 22
  colour: [0.85, 0.1, 0.1]
  max_speed: 25                  # cm/s, slower than the robot: avoiding it works
  sight_range: 150               # cm rim to rim, in line of sight
  wander_radius: 90
  leash: 260                     # pursues the robot only this close to its post

robot:                           # Pioneer-like
  radius: 22
  wheel_base: 33
  max_speed: 40                  # cm/s per wheel
  sensors: {angles: [-90, -50, -25, 0, 25, 50, 90], range: 60, noise: 1.0}
  detector: {range: 90}          # colour detector, all round, in line of sight
  search: {turn_interval: 10}    # mean seconds between random turns

battery:
  thresholds: {medium: 0.6, low: 0.3, dead: 0.05}
  drain:                         # per cm driven, and per second of each activity
    per_cm: 0.00006
    searching: 0.0004
    supplying: 0.0025
    fighting: 0.012
    returning: 0.0004
    waiting: 0.0004

gripper:
  fault_rate: 0.001              # per second away from the base

supply:
  fail_rate: 0.008               # per second in contact: the unit drops the supply
  contact: 4                     # cm rim to rim
  approach_timeout: 40           # s to reach the unit

fight:                           # hits per second in contact; each takes damage off a health of 1
  robot_hits: {full: 0.7, empty: 0.1}   # linear in the battery level
  enemy_hits: 0.3
  robot_damage: 0.2
  enemy_damage: 0.2
  contact: 6                     # cm rim to rim

mission:
  max_time: 1800                 # s
  control_rate: 10               # Hz
  physics_oversampling: 2

change:                          # missions 0..299 as above; from mission 300 on:
  after_mission: 300
  scale: {enemy_hits: 3, enemy_sight_range: 1.5, enemy_leash: 1.5, gripper_fault_rate: 4}
