// Scenario files (docs/scenario-format.md), read with yaml-cpp.
#include "musel/robot/scenario/scenario.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "musel/error.hpp"
#include "robot/scenario/scenario_yaml.hpp"
#include "util/files.hpp"
#include "util/yaml_fields.hpp"

namespace musel {

std::string to_string(activity a) {
  switch (a) {
    case activity::searching:
      return "searching";
    case activity::supplying:
      return "supplying";
    case activity::fighting:
      return "fighting";
    case activity::returning:
      return "returning";
    case activity::waiting:
      return "waiting";
  }
  return "?";
}

double scenario::win_probability(double level) const {
  const double x = std::clamp(level, 0.0, 1.0);
  return win_at_empty + (win_at_full - win_at_empty) * x;
}

namespace {

void check(bool ok, const std::string& message) {
  if (!ok) throw model_error("scenario: " + message);
}

void check_probability(double p, const char* what) {
  check(std::isfinite(p) && p >= 0.0 && p <= 1.0,
        fmt::format("{} must be a probability in [0, 1], got {}", what, p));
}

void check_rate(double r, const char* what) {
  check(std::isfinite(r) && r >= 0.0, fmt::format("{} must be a rate >= 0, got {}", what, r));
}

void check_law(const duration_law& d, const char* what) {
  check(std::isfinite(d.mean) && d.mean > 0.0,
        fmt::format("{}: the mean duration must be > 0, got {}", what, d.mean));
  check(std::isfinite(d.shape) && d.shape > 0.0,
        fmt::format("{}: the shape must be > 0, got {}", what, d.shape));
}

// A field a change may scale: where it is, and whether it must stay a probability.
struct scalable_field {
  const char* name;
  double& (*get)(scenario&);
  bool probability;
};

const std::vector<scalable_field>& scalable_fields() {
  static const std::vector<scalable_field> fields = {
      {"blue_unit_rate", [](scenario& s) -> double& { return s.blue_unit_rate; }, false},
      {"pink_unit_rate", [](scenario& s) -> double& { return s.pink_unit_rate; }, false},
      {"enemy_rate", [](scenario& s) -> double& { return s.enemy_rate; }, false},
      {"supply_success", [](scenario& s) -> double& { return s.supply_success; }, true},
      {"win_at_full", [](scenario& s) -> double& { return s.win_at_full; }, true},
      {"win_at_empty", [](scenario& s) -> double& { return s.win_at_empty; }, true},
      {"gripper_fault_rate", [](scenario& s) -> double& { return s.gripper_fault_rate; }, false},
      {"drain_searching", [](scenario& s) -> double& { return s.drain[0]; }, false},
      {"drain_supplying", [](scenario& s) -> double& { return s.drain[1]; }, false},
      {"drain_fighting", [](scenario& s) -> double& { return s.drain[2]; }, false},
      {"drain_returning", [](scenario& s) -> double& { return s.drain[3]; }, false},
      {"drain_waiting", [](scenario& s) -> double& { return s.drain[4]; }, false},
  };
  return fields;
}

const scalable_field* find_scalable(const std::string& name) {
  for (const auto& f : scalable_fields())
    if (name == f.name) return &f;
  return nullptr;
}

void validate_fields(const scenario& s);

}  // namespace

const std::vector<std::string>& scalable_scenario_fields() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& f : scalable_fields()) out.emplace_back(f.name);
    return out;
  }();
  return names;
}

void check_change(const scenario_change& c, const std::vector<std::string>& fields,
                  const std::string& document, const std::string& fields_are) {
  check(c.after_mission >= 1,
        fmt::format("change.after_mission must be >= 1 (mission 0 is the first; a change from "
                    "the start is just another {})",
                    document));
  for (std::size_t i = 0; i < c.scale.size(); ++i) {
    const auto& [name, factor] = c.scale[i];
    check(std::find(fields.begin(), fields.end(), name) != fields.end(),
          fmt::format("change.scale: '{}' is not {}{}", name, fields_are,
                      did_you_mean(name, fields)));
    check(std::isfinite(factor) && factor > 0.0,
          fmt::format("change.scale.{} must be a finite factor > 0, got {}", name, factor));
    for (std::size_t j = 0; j < i; ++j)
      check(c.scale[j].first != name, fmt::format("change.scale names '{}' twice", name));
  }
}

scenario changed(const scenario& s) {
  scenario out = s;
  out.change.reset();
  if (!s.change) return out;
  check_change(*s.change, scalable_scenario_fields(), "scenario",
               "a rate or probability of the scenario");
  for (const auto& [name, factor] : s.change->scale) {
    const scalable_field* f = find_scalable(name);
    double& x = f->get(out);
    const double before = x;
    x *= factor;
    if (f->probability)
      check(x >= 0.0 && x <= 1.0,
            fmt::format("change.scale.{}: {} x {} = {} is not a probability in [0, 1]", name,
                        before, factor, x));
  }
  validate_fields(out);
  return out;
}

void validate(const scenario& s) {
  validate_fields(s);
  if (s.change) changed(s);  // checks the change and the scenario it makes
}

namespace {

void validate_fields(const scenario& s) {
  check_rate(s.blue_unit_rate, "search.blue_unit");
  check_rate(s.pink_unit_rate, "search.pink_unit");
  check_rate(s.enemy_rate, "search.enemy");
  check(s.blue_unit_rate + s.pink_unit_rate + s.enemy_rate > 0.0,
        "the search finds nothing: every encounter rate is 0");
  check_law(s.supply_blue, "supply.blue");
  check_law(s.supply_pink, "supply.pink");
  check_probability(s.supply_success, "supply.success");
  check_law(s.fight, "fight.duration");
  check_probability(s.win_at_full, "fight.win_probability.full");
  check_probability(s.win_at_empty, "fight.win_probability.empty");
  check_law(s.return_trip, "return.duration");
  static const char* names[num_activities] = {"battery.drain.searching", "battery.drain.supplying",
                                              "battery.drain.fighting", "battery.drain.returning",
                                              "battery.drain.waiting"};
  for (std::size_t i = 0; i < num_activities; ++i) check_rate(s.drain[i], names[i]);
  check(s.medium_level < 1.0 && s.low_level < s.medium_level && s.dead_level < s.low_level &&
            s.dead_level >= 0.0,
        fmt::format("battery thresholds must satisfy 1 > medium > low > dead >= 0, got medium "
                    "{}, low {}, dead {}",
                    s.medium_level, s.low_level, s.dead_level));
  check_rate(s.gripper_fault_rate, "gripper.fault_rate");
  check(std::isfinite(s.max_mission_time) && s.max_mission_time > 0.0,
        "mission.max_time must be > 0");
  check(s.max_mission_events > 0, "mission.max_events must be > 0");
}

}  // namespace

namespace {

class scenario_reader : detail::yaml_fields {
 public:
  explicit scenario_reader(std::string source)
      : yaml_fields(std::move(source), "the scenario"), source_(this->source()) {}

  scenario read(const std::string& text) {
    const YAML::Node doc = load_versioned(
        text, "musel-scenario", "a scenario file is a map (musel-scenario: 1, name, search, ...)",
        {{"automata",
          "this is a model file, not a scenario (a scenario starts with 'musel-scenario: 1'; "
          "see docs/scenario-format.md)"}});
    scenario s;
    s.source = source_;
    map(doc, "",
        {{"musel-scenario", version_one("musel-scenario", "scenario")},
         {"name", [&](const YAML::Node& v) { s.name = scalar(v, "name"); }},
         {"time_unit", [&](const YAML::Node& v) { s.time_unit = scalar(v, "time_unit"); }},
         {"search",
          [&](const YAML::Node& v) {
            map(v, "search",
                {{"blue_unit", rate(s.blue_unit_rate, "search.blue_unit")},
                 {"pink_unit", rate(s.pink_unit_rate, "search.pink_unit")},
                 {"enemy", rate(s.enemy_rate, "search.enemy")}});
          }},
         {"supply",
          [&](const YAML::Node& v) {
            map(v, "supply",
                {{"blue", law(s.supply_blue, "supply.blue")},
                 {"pink", law(s.supply_pink, "supply.pink")},
                 {"success", probability(s.supply_success, "supply.success")}});
          }},
         {"fight",
          [&](const YAML::Node& v) {
            map(v, "fight",
                {{"duration", law(s.fight, "fight.duration")},
                 {"win_probability", [&](const YAML::Node& w) {
                    map(w, "fight.win_probability",
                        {{"full", probability(s.win_at_full, "fight.win_probability.full")},
                         {"empty", probability(s.win_at_empty, "fight.win_probability.empty")}});
                  }}});
          }},
         {"return",
          [&](const YAML::Node& v) {
            map(v, "return", {{"duration", law(s.return_trip, "return.duration")}});
          }},
         {"battery",
          [&](const YAML::Node& v) {
            map(v, "battery",
                {{"thresholds",
                  [&](const YAML::Node& t) {
                    map(t, "battery.thresholds",
                        {{"medium", probability(s.medium_level, "battery.thresholds.medium")},
                         {"low", probability(s.low_level, "battery.thresholds.low")},
                         {"dead", probability(s.dead_level, "battery.thresholds.dead")}});
                  }},
                 {"drain", [&](const YAML::Node& d) {
                    std::vector<entry> rates;
                    for (std::size_t i = 0; i < num_activities; ++i) {
                      const std::string a = to_string(static_cast<activity>(i));
                      rates.push_back({a, rate(s.drain[i], "battery.drain." + a)});
                    }
                    map(d, "battery.drain", rates);
                  }}});
          }},
         {"gripper",
          [&](const YAML::Node& v) {
            map(v, "gripper", {{"fault_rate", rate(s.gripper_fault_rate, "gripper.fault_rate")}});
          }},
         {"mission",
          [&](const YAML::Node& v) {
            map(v, "mission",
                {{"max_time",
                  [&](const YAML::Node& n) { s.max_mission_time = number(n, "mission.max_time"); }},
                 {"max_events", [&](const YAML::Node& n) {
                    const long long k = integer(n, "mission.max_events");
                    if (k <= 0) fail(n, "mission.max_events must be > 0");
                    s.max_mission_events = static_cast<std::size_t>(k);
                  }}});
          }},
         {"events", [&](const YAML::Node& v) { read_scenario_events(*this, v, s.events); }},
         {"change", [&](const YAML::Node& v) {
            s.change = read_scenario_change(*this, v, scalable_scenario_fields(), "world",
                                            "{enemy_rate: 3}");
          }}});
    check_document([&] { validate(s); });
    return s;
  }

 private:
  handler law(duration_law& out, std::string what) {
    return [this, &out, what](const YAML::Node& n) {
      map(n, what,
          {{"mean",
            [&](const YAML::Node& m) {
              out.mean = number(m, what + ".mean");
              if (out.mean <= 0.0) fail(m, fmt::format("{}.mean must be > 0", what));
            }},
           {"shape", [&](const YAML::Node& m) {
              out.shape = number(m, what + ".shape");
              if (out.shape <= 0.0) fail(m, fmt::format("{}.shape must be > 0", what));
            }}});
    };
  }

  const std::string& source_;
};

}  // namespace

scenario parse_scenario_yaml(const std::string& text, const std::string& source) {
  return scenario_reader(source).read(text);
}

scenario read_scenario(const std::filesystem::path& file) {
  return parse_scenario_yaml(detail::read_file(file, "the scenario file"), file.string());
}

scenario_change read_scenario_change(const detail::yaml_fields& y, const YAML::Node& v,
                                     const std::vector<std::string>& names,
                                     const std::string& world, const std::string& example) {
  scenario_change c;
  bool after = false;
  bool scale = false;
  y.map(v, "change",
        {{"after_mission",
          [&](const YAML::Node& n) {
            const long long k = y.integer(n, "change.after_mission");
            if (k < 1) y.fail(n, "change.after_mission must be >= 1");
            c.after_mission = static_cast<std::size_t>(k);
            after = true;
          }},
         {"scale", [&](const YAML::Node& n) {
            std::vector<detail::yaml_fields::entry> fields;
            for (const std::string& name : names)
              fields.push_back(
                  {name, [&y, &c, name](const YAML::Node& f) {
                     const double x = y.number(f, "change.scale." + name);
                     if (!(x > 0.0))
                       y.fail(f, fmt::format("change.scale.{} must be a factor > 0", name));
                     c.scale.emplace_back(name, x);
                   }});
            y.map(n, "change.scale", fields);
            if (c.scale.empty()) y.fail(n, "change.scale names no field to scale");
            scale = true;
          }}});
  if (!after)
    y.fail(v,
           fmt::format("change needs after_mission (the first mission of the changed {})", world));
  if (!scale) y.fail(v, fmt::format("change needs scale (the factors, e.g. {})", example));
  return c;
}

void read_scenario_events(const detail::yaml_fields& y, const YAML::Node& node,
                          scenario_events& ev) {
  std::vector<detail::yaml_fields::entry> entries;
  auto add = [&](const char* key, std::string& field) {
    entries.push_back({key, [&y, &field, key](const YAML::Node& n) {
                         field = y.scalar(n, fmt::format("events.{}", key));
                         if (field.empty()) y.fail(n, fmt::format("events.{} is empty", key));
                       }});
  };
  add("start_mission", ev.start_mission);
  add("search", ev.search);
  add("find_blue_unit", ev.find_blue_unit);
  add("find_pink_unit", ev.find_pink_unit);
  add("find_enemy", ev.find_enemy);
  add("proceed_to_supply", ev.proceed_to_supply);
  add("ignore_unit", ev.ignore_unit);
  add("fight_enemy", ev.fight_enemy);
  add("avoid_enemy", ev.avoid_enemy);
  add("finish_supply", ev.finish_supply);
  add("fail_supply", ev.fail_supply);
  add("win_fight", ev.win_fight);
  add("lose_fight", ev.lose_fight);
  add("battery_medium", ev.battery_medium);
  add("battery_low", ev.battery_low);
  add("battery_dead", ev.battery_dead);
  add("gripper_fault", ev.gripper_fault);
  add("abort_mission", ev.abort_mission);
  add("return_to_base", ev.return_to_base);
  add("ignore_anomaly", ev.ignore_anomaly);
  add("return_successfully", ev.return_successfully);
  y.map(node, "events", entries);
}

}  // namespace musel
