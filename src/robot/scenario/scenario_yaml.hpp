#pragma once
// The `events:` map of the robot's YAML files (scenario and arena), renaming Table I's events.
#include "musel/robot/scenario/scenario.hpp"
#include "util/yaml_fields.hpp"

namespace musel {

/// Reads `events:` into ev; unknown keys and empty names are located errors.
void read_scenario_events(const detail::yaml_fields& y, const YAML::Node& node,
                          scenario_events& ev);

}  // namespace musel
