#pragma once
/// The mission scenario the robot simulator runs (docs/scenario-format.md): encounter rates,
/// activity durations, a continuous battery drained per activity, gripper faults, the chance
/// of winning a fight. It describes the world, never the model: no event costs appear here.
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace musel {

/// A gamma-distributed duration given by its mean and shape (shape 1: exponential).
struct duration_law {
  double mean = 1.0;
  double shape = 1.0;
};

/// What the robot is doing; the battery drains at a rate per activity.
enum class activity { searching, supplying, fighting, returning, waiting };
inline constexpr std::size_t num_activities = 5;
/// "searching", "supplying", ...
std::string to_string(activity a);

/// The names of the model events the simulator reports and accepts (Table I of the paper).
/// Defaults are the names of examples/robot/plant.yaml; a scenario may rename any of them.
struct scenario_events {
  std::string start_mission = "start_mission";
  std::string search = "search";
  std::string find_blue_unit = "find_blue_unit";
  std::string find_pink_unit = "find_pink_unit";
  std::string find_enemy = "find_enemy";
  std::string proceed_to_supply = "proceed_to_supply";
  std::string ignore_unit = "ignore_unit";
  std::string fight_enemy = "fight_enemy";
  std::string avoid_enemy = "avoid_enemy";
  std::string finish_supply = "finish_supply";
  std::string fail_supply = "fail_supply";
  std::string win_fight = "win_fight";
  std::string lose_fight = "lose_fight";
  std::string battery_medium = "battery_medium";
  std::string battery_low = "battery_low";
  std::string battery_dead = "battery_dead";
  std::string gripper_fault = "gripper_fault";
  std::string abort_mission = "abort_mission";
  std::string return_to_base = "return_to_base";
  std::string ignore_anomaly = "ignore_anomaly";
  std::string return_successfully = "return_successfully";
};

/// A change of the world during a run (docs/scenario-format.md, `change:`): missions
/// 0 .. after_mission − 1 run the scenario as written, missions after_mission on run
/// changed(scenario), whose rates and probabilities named in `scale` are multiplied by their
/// factors. For a model whose costs drift under a fixed supervisor (on-line adaptation).
struct scenario_change {
  std::size_t after_mission = 0;  ///< ≥ 1
  /// (field, factor > 0) in the file's order; a field is one of scalable_scenario_fields().
  std::vector<std::pair<std::string, double>> scale;
};

/// Checks a change's own form, for a scenario or an arena alike: after_mission ≥ 1, every
/// name one of `fields` (with a did-you-mean hint), finite factors > 0, no name twice.
/// `document` ("scenario", "arena") and `fields_are` ("a rate or probability of the
/// scenario") word the messages. Throws model_error. What the factors make of the fields is
/// for changed() to check.
void check_change(const scenario_change& c, const std::vector<std::string>& fields,
                  const std::string& document, const std::string& fields_are);

/// A scenario. Times are in the scenario's time unit (minutes in the shipped one); the battery
/// level is a fraction of a full charge, 1 at the start of every mission.
struct scenario {
  std::string name;
  std::string source;  ///< the file it came from
  std::string time_unit = "minute";

  /// Encounter rates while searching (per time unit; exponential clocks on searching time).
  double blue_unit_rate = 0.05;
  double pink_unit_rate = 0.05;
  double enemy_rate = 0.04;

  /// Supply of each unit, and the chance that a supply with a working gripper finishes (a
  /// faulty gripper always fails).
  duration_law supply_blue{8.0, 4.0};
  duration_law supply_pink{14.0, 4.0};
  double supply_success = 0.9;

  /// Fights: the chance of winning is linear in the battery level at the end of the fight,
  /// from win_at_empty (level 0) to win_at_full (level 1).
  duration_law fight{6.0, 3.0};
  double win_at_full = 0.85;
  double win_at_empty = 0.25;

  /// Time to get back to the base once the robot heads home.
  duration_law return_trip{12.0, 4.0};

  /// Battery: drain per time unit for each activity (indexed by activity), and the levels at
  /// which the battery reports medium, low and dead (1 > medium > low > dead >= 0).
  double drain[num_activities] = {0.010, 0.012, 0.030, 0.008, 0.002};
  double medium_level = 0.6;
  double low_level = 0.3;
  double dead_level = 0.05;

  /// Gripper faults per time unit away from the base (an exponential clock).
  double gripper_fault_rate = 0.003;

  /// A mission still running after this long is cut off (outcome timeout). Also a cap on
  /// events per mission, against supervisors that make the robot cycle without end.
  double max_mission_time = 5000.0;
  std::size_t max_mission_events = 100000;

  scenario_events events;

  /// None: the world stays as written for every mission.
  std::optional<scenario_change> change;

  /// P(win) at battery level `level` (clamped to [0, 1]).
  double win_probability(double level) const;
};

/// Checks ranges (rates and probabilities, thresholds in order, positive means and shapes,
/// and a change: after_mission ≥ 1, known fields named once, finite factors > 0, a valid
/// changed scenario); throws model_error naming the field.
void validate(const scenario& s);

/// The fields a change may scale, by the names `change.scale` uses: the encounter rates
/// (blue_unit_rate, pink_unit_rate, enemy_rate), the probabilities (supply_success,
/// win_at_full, win_at_empty), gripper_fault_rate and the drains (drain_searching, ...,
/// drain_waiting).
const std::vector<std::string>& scalable_scenario_fields();

/// The scenario after its change: every scaled field multiplied by its factor, `change`
/// removed (a scenario without a change comes back as it is). Throws model_error when a field
/// is unknown or a scaled probability leaves [0, 1] (naming the field, the value and the
/// factor), or the changed scenario is otherwise invalid.
///
///     const scenario after = changed(read_scenario("examples/robot/scenario-drift.yaml"));
scenario changed(const scenario& s);

/// The world of mission `index`: `s` itself before its change (or without one), otherwise
/// `after`, which is changed(s) (computed once by the caller).
inline const scenario& at_mission(const scenario& s, const scenario& after, std::size_t index) {
  return s.change && index >= s.change->after_mission ? after : s;
}

/// Parses a scenario (YAML, docs/scenario-format.md). Throws parse_error with
/// file:line:column diagnostics for unknown keys (with a "did you mean" hint), wrong types and
/// values out of range.
///
///     scenario s = read_scenario("examples/robot/scenario.yaml");
scenario parse_scenario_yaml(const std::string& text, const std::string& source);
scenario read_scenario(const std::filesystem::path& file);

}  // namespace musel
