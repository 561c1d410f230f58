// musel::robot objects the tests of the paper's application share (musel::robot only).
#pragma once

#include "musel/robot/enki/arena.hpp"
#include "support/fixtures.hpp"

namespace musel::fixtures {

// The arena of examples/robot/arena.yaml, read once per test process.
inline const arena_scenario& robot_arena() {
  static const arena_scenario a = read_arena_scenario(robot_file("arena.yaml"));
  return a;
}

}  // namespace musel::fixtures
