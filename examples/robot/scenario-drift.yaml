# The battlefield of examples/robot/scenario.yaml, which changes after 600 missions: from mission
# 600 on the enemy is met three times as often and is stronger (a fight is won with probability
# 0.1 + 0.47 b at battery level b instead of 0.2 + 0.75 b, below the 2/3 a fight needs at any
# level), and the gripper fails four times as often (docs/scenario-format.md, "change"; why
# these factors: examples/robot/README.md). The model never sees these numbers: it only sees
# the events.
musel-scenario: 1
name: supply-and-combat-drift
time_unit: minute

search:                  # encounters per minute of searching (exponential clocks)
  blue_unit: 0.05
  pink_unit: 0.04
  enemy: 0.04

supply:                  # gamma durations: the pink unit is farther away
  blue: {mean: 8, shape: 4}
  pink: {mean: 14, shape: 4}
  success: 0.9           # a supply with a working gripper finishes; a faulty gripper fails

fight:
  duration: {mean: 5, shape: 3}
  win_probability:       # linear in the battery level at the end of the fight
    full: 0.95
    empty: 0.2

return:
  duration: {mean: 12, shape: 4}

battery:
  thresholds: {medium: 0.6, low: 0.3, dead: 0.05}
  drain:                 # fraction of a full charge per minute
    searching: 0.010
    supplying: 0.012
    fighting: 0.020      # fighting costs more than supplying
    returning: 0.008
    waiting: 0.002

gripper:
  fault_rate: 0.003      # per minute away from the base

mission:
  max_time: 5000
  max_events: 100000

change:                  # missions 0..599 as above; from mission 600 on:
  after_mission: 600
  scale: {enemy_rate: 3, win_at_full: 0.6, win_at_empty: 0.5, gripper_fault_rate: 4}
