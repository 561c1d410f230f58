// musel objects the tests share: the plants of the shipped examples, and the
// cost of a transition by names. Paths and files are in support/fixtures.hpp.
#pragma once

#include <stdexcept>
#include <string>

#include "musel/io/model_file.hpp"
#include "support/fixtures.hpp"

namespace musel::fixtures {

// The plant of a shipped example model, examples/<relative> ("three-state-machine.yaml",
// "robot/spec-s1.yaml"), as the model file gives it (with its costs, if it has any).
inline automaton example_plant(const std::string& relative) {
  return build_plant(read_model(example_file(relative)));
}

// The robot plant of examples/robot/plant.yaml, without event costs.
inline automaton robot_plant() {
  return example_plant("robot/plant.yaml");
}

// The robot plant with the event costs of examples/robot/costs.csv.
inline automaton costed_robot_plant() {
  automaton g = robot_plant();
  apply_costs(g, read_costs_csv(robot_file("costs.csv")));
  return g;
}

// The robot plant without costs, built once per test process, for tests that consult it often.
inline const automaton& cached_robot_plant() {
  static const automaton g = robot_plant();
  return g;
}

// The cost of the transition state --event--> in g (which must have costs). Throws
// std::runtime_error naming the state, event or transition that g lacks.
inline double cost_of(const automaton& g, const std::string& state, const std::string& event) {
  const auto s = g.find_state(state);
  if (!s) throw std::runtime_error("no state " + state);
  const auto e = g.events().find(event);
  if (!e) throw std::runtime_error("no event " + event);
  const std::size_t i = g.find_transition(*s, *e);
  if (i == automaton::npos) throw std::runtime_error("no transition " + state + "," + event);
  return g.costs()[i];
}

}  // namespace musel::fixtures
