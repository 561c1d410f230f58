#pragma once
// The parts the robot's YAML files (scenario and arena) share: the `events:` map, renaming
// Table I's events, and the `change:` map of a world that changes after a mission.
#include "musel/robot/scenario/scenario.hpp"
#include "util/yaml_fields.hpp"

namespace musel {

/// Reads `events:` into ev; unknown keys and empty names are located errors.
void read_scenario_events(const detail::yaml_fields& y, const YAML::Node& node,
                          scenario_events& ev);

/// Reads `change: {after_mission: N, scale: {field: factor, ...}}`; both keys are required,
/// `fields` are the names scale may use, `world` names the file's world in messages ("world",
/// "arena") and `example` is the scale shown when it is missing ("{enemy_rate: 3}").
scenario_change read_scenario_change(const detail::yaml_fields& y, const YAML::Node& node,
                                     const std::vector<std::string>& fields,
                                     const std::string& world, const std::string& example);

}  // namespace musel
