#pragma once
/// Mission statistics: one row of the paper's Table III and the series of its Figure 5, with
/// the one field table that every output renders (JSON, CSV and text), so that `musel
/// evaluate`, `musel simulate`, `musel paper` and the report name every figure alike.
#include <cstddef>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

namespace musel {

/// One row of Table III, and the series behind Figure 5.
struct mission_statistics {
  std::string name;
  std::size_t missions = 0;
  std::size_t units_found = 0;  ///< find_blue_unit + find_pink_unit
  std::size_t proceed_to_supply = 0;
  std::size_t finish_supply = 0;
  std::size_t fail_supply = 0;
  std::size_t enemies_found = 0;
  std::size_t fights = 0;       ///< fight_enemy
  std::size_t wins = 0;         ///< win_fight
  std::size_t robots_lost = 0;  ///< destroyed + stranded
  std::size_t destroyed = 0;
  std::size_t stranded = 0;
  std::size_t returned = 0;
  std::size_t timeouts = 0;
  std::size_t aborts = 0;  ///< abort_mission
  std::size_t events = 0;
  std::size_t unmodelled = 0;  ///< events the model did not allow where they happened
  std::size_t waits = 0;       ///< decisions where the supervisor enabled nothing
  std::size_t resyncs = 0;
  double mission_time = 0.0;  ///< total
  /// μ at the initial state of the closed loop, from the identified costs (if known).
  std::optional<double> mu_initial;
  /// Performance of each mission (Σ χ over the plant states it visits), and its running sum.
  std::vector<double> performance;
  std::vector<double> cumulative;
  double cumulative_performance() const { return cumulative.empty() ? 0.0 : cumulative.back(); }
  /// proceed_to_supply / units_found (0 when no unit was found).
  double proceed_ratio() const;
};

/// One field of mission_statistics, as JSON and CSV name it.
struct statistics_field {
  const char* key;
  /// Its value; nullopt when unknown (mu_initial without costs).
  std::optional<double> (*value)(const mission_statistics&);
  bool count;  ///< a whole number
};

/// Every field, in the order the outputs list them: missions, units_found, proceed_to_supply,
/// proceed_ratio, finish_supply, fail_supply, enemies_found, fights, wins, robots_lost,
/// destroyed, stranded, returned, timeouts, aborts, events, unmodelled, waits, resyncs,
/// mission_time, mu_initial, cumulative_performance.
const std::vector<statistics_field>& statistics_fields();

/// {"name", then every field}; counts as integers, an unknown value as null.
nlohmann::json statistics_to_json(const mission_statistics& s);

/// A CSV with one column per row of `columns`: `item,<name>...`, then `extra` rows (item and
/// one cell per column, for figures beside the statistics such as a supervisor's size), then
/// one line per field.
std::string statistics_csv(const std::vector<mission_statistics>& columns,
                           const std::vector<std::vector<std::string>>& extra = {});

/// The lines of Table III for people: a label and a cell per contender ("win / fight": 12/20).
struct statistics_line {
  const char* label;
  std::string (*cell)(const mission_statistics&);
};
const std::vector<statistics_line>& table3_lines();

/// Table III's rows (label, then a cell per column), for a text or Markdown table.
std::vector<std::vector<std::string>> table3_rows(const std::vector<mission_statistics>& columns);

}  // namespace musel
