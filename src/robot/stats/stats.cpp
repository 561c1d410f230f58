// The one field table of the mission statistics, and its renderings.
#include "musel/robot/stats/stats.hpp"

#include <fmt/format.h>

#include <nlohmann/json.hpp>

#include "util/text.hpp"

namespace musel {

double mission_statistics::proceed_ratio() const {
  return units_found == 0
             ? 0.0
             : static_cast<double>(proceed_to_supply) / static_cast<double>(units_found);
}

namespace {

using field_value = std::optional<double>;

template <std::size_t mission_statistics::*member>
field_value count_of(const mission_statistics& s) {
  return static_cast<double>(s.*member);
}

}  // namespace

const std::vector<statistics_field>& statistics_fields() {
  using s = mission_statistics;
  static const std::vector<statistics_field> fields = {
      {"missions", count_of<&s::missions>, true},
      {"units_found", count_of<&s::units_found>, true},
      {"proceed_to_supply", count_of<&s::proceed_to_supply>, true},
      {"proceed_ratio", [](const s& r) -> field_value { return r.proceed_ratio(); }, false},
      {"finish_supply", count_of<&s::finish_supply>, true},
      {"fail_supply", count_of<&s::fail_supply>, true},
      {"enemies_found", count_of<&s::enemies_found>, true},
      {"fights", count_of<&s::fights>, true},
      {"wins", count_of<&s::wins>, true},
      {"robots_lost", count_of<&s::robots_lost>, true},
      {"destroyed", count_of<&s::destroyed>, true},
      {"stranded", count_of<&s::stranded>, true},
      {"returned", count_of<&s::returned>, true},
      {"timeouts", count_of<&s::timeouts>, true},
      {"aborts", count_of<&s::aborts>, true},
      {"events", count_of<&s::events>, true},
      {"unmodelled", count_of<&s::unmodelled>, true},
      {"waits", count_of<&s::waits>, true},
      {"resyncs", count_of<&s::resyncs>, true},
      {"mission_time", [](const s& r) -> field_value { return r.mission_time; }, false},
      {"mu_initial", [](const s& r) -> field_value { return r.mu_initial; }, false},
      {"cumulative_performance",
       [](const s& r) -> field_value { return r.cumulative_performance(); }, false},
  };
  return fields;
}

nlohmann::json statistics_to_json(const mission_statistics& s) {
  nlohmann::json j;
  j["name"] = s.name;
  for (const statistics_field& f : statistics_fields()) {
    const field_value v = f.value(s);
    if (!v)
      j[f.key] = nullptr;
    else if (f.count)
      j[f.key] = static_cast<std::uint64_t>(*v);
    else
      j[f.key] = *v;
  }
  return j;
}

std::string statistics_csv(const std::vector<mission_statistics>& columns,
                           const std::vector<std::vector<std::string>>& extra) {
  std::string out = "item";
  for (const auto& c : columns) out += "," + detail::csv_field(c.name);
  out += '\n';
  for (const auto& row : extra) {
    for (std::size_t i = 0; i < row.size(); ++i) out += (i ? "," : "") + detail::csv_field(row[i]);
    out += '\n';
  }
  for (const statistics_field& f : statistics_fields()) {
    out += f.key;
    for (const auto& c : columns) {
      const field_value v = f.value(c);
      out += v ? fmt::format(",{}", *v) : std::string(",");
    }
    out += '\n';
  }
  return out;
}

const std::vector<statistics_line>& table3_lines() {
  using s = mission_statistics;
  static const std::vector<statistics_line> lines = {
      {"proceed to supply / units found",
       [](const s& r) { return fmt::format("{}/{}", r.proceed_to_supply, r.units_found); }},
      {"proceed ratio",
       [](const s& r) { return fmt::format("{:.2f}%", 100.0 * r.proceed_ratio()); }},
      {"finish supply", [](const s& r) { return fmt::format("{}", r.finish_supply); }},
      {"win / fight", [](const s& r) { return fmt::format("{}/{}", r.wins, r.fights); }},
      {"robots lost (fight + battery)",
       [](const s& r) {
         return fmt::format("{} ({}+{})", r.robots_lost, r.destroyed, r.stranded);
       }},
      {"μ(initial)",
       [](const s& r) {
         return r.mu_initial ? fmt::format("{:.4f}", *r.mu_initial) : std::string("-");
       }},
      {"cumulative performance",
       [](const s& r) { return fmt::format("{:.2f}", r.cumulative_performance()); }},
      {"returned / aborts", [](const s& r) { return fmt::format("{}/{}", r.returned, r.aborts); }},
      {"unmodelled events", [](const s& r) { return fmt::format("{}", r.unmodelled); }},
  };
  return lines;
}

std::vector<std::vector<std::string>> table3_rows(const std::vector<mission_statistics>& columns) {
  std::vector<std::vector<std::string>> rows;
  for (const statistics_line& l : table3_lines()) {
    std::vector<std::string> row = {l.label};
    for (const auto& c : columns) row.push_back(l.cell(c));
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace musel
