// Arena scenario files (docs/arena-format.md), read with yaml-cpp in the style of
// src/sim/scenario.cpp: every value located, unknown keys with a did-you-mean hint.
#include "musel/robot/enki/arena.hpp"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <functional>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "musel/error.hpp"
#include "robot/scenario/scenario_yaml.hpp"
#include "util/files.hpp"
#include "util/yaml_fields.hpp"

namespace musel {

namespace {

constexpr double deg = std::numbers::pi / 180.0;

void check(bool ok, const std::string& message) {
  if (!ok) throw model_error("arena scenario: " + message);
}

void check_positive(double v, const std::string& what) {
  check(std::isfinite(v) && v > 0.0, fmt::format("{} must be > 0, got {}", what, v));
}

void check_rate(double v, const std::string& what) {
  check(std::isfinite(v) && v >= 0.0, fmt::format("{} must be >= 0, got {}", what, v));
}

// The corners of a box, counter-clockwise.
std::array<vec2, 4> corners(const arena_box& b) {
  const double c = std::cos(b.angle), s = std::sin(b.angle);
  const double hw = b.width / 2, hh = b.height / 2;
  std::array<vec2, 4> out;
  const double lx[4] = {-hw, hw, hw, -hw}, ly[4] = {-hh, -hh, hh, hh};
  for (int i = 0; i < 4; ++i)
    out[i] = {b.center.x + c * lx[i] - s * ly[i], b.center.y + s * lx[i] + c * ly[i]};
  return out;
}

// A field an arena's change may scale, and the largest value it may take (0: no bound).
struct scalable_arena_field {
  const char* name;
  double& (*get)(arena_scenario&);
  double at_most;
};

const std::vector<scalable_arena_field>& arena_fields() {
  static const std::vector<scalable_arena_field> fields = {
      {"gripper_fault_rate", [](arena_scenario& s) -> double& { return s.gripper_fault_rate; }, 0},
      {"supply_fail_rate", [](arena_scenario& s) -> double& { return s.supply.fail_rate; }, 0},
      {"robot_hits_full", [](arena_scenario& s) -> double& { return s.fight.robot_hits_full; }, 0},
      {"robot_hits_empty", [](arena_scenario& s) -> double& { return s.fight.robot_hits_empty; },
       0},
      {"enemy_hits", [](arena_scenario& s) -> double& { return s.fight.enemy_hits; }, 0},
      {"robot_damage", [](arena_scenario& s) -> double& { return s.fight.robot_damage; }, 1},
      {"enemy_damage", [](arena_scenario& s) -> double& { return s.fight.enemy_damage; }, 1},
      {"enemy_max_speed", [](arena_scenario& s) -> double& { return s.enemy.max_speed; }, 0},
      {"enemy_sight_range", [](arena_scenario& s) -> double& { return s.enemy.sight_range; }, 0},
      {"enemy_leash", [](arena_scenario& s) -> double& { return s.enemy.leash; }, 0},
  };
  return fields;
}

const scalable_arena_field* find_arena_field(const std::string& name) {
  for (const auto& f : arena_fields())
    if (name == f.name) return &f;
  return nullptr;
}

void validate_fields(const arena_scenario& s);

}  // namespace

const std::vector<std::string>& scalable_arena_fields() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& f : arena_fields()) out.emplace_back(f.name);
    return out;
  }();
  return names;
}

arena_scenario changed(const arena_scenario& s) {
  arena_scenario out = s;
  out.change.reset();
  if (!s.change) return out;
  check_change(*s.change, scalable_arena_fields(), "arena", "a field a change may scale");
  for (const auto& [name, factor] : s.change->scale) {
    const scalable_arena_field* f = find_arena_field(name);
    double& x = f->get(out);
    const double before = x;
    x *= factor;
    if (f->at_most > 0)
      check(x <= f->at_most, fmt::format("change.scale.{}: {} x {} = {} is more than {}", name,
                                         before, factor, x, f->at_most));
  }
  validate_fields(out);
  return out;
}

std::vector<double> default_sensor_angles() {
  return {-90 * deg, -50 * deg, -25 * deg, 0.0, 25 * deg, 50 * deg, 90 * deg};
}

double distance_to_box(const arena_box& b, vec2 p) {
  const double c = std::cos(b.angle), s = std::sin(b.angle);
  const double dx = p.x - b.center.x, dy = p.y - b.center.y;
  const double lx = c * dx + s * dy, ly = -s * dx + c * dy;
  const double ox = std::max(0.0, std::abs(lx) - b.width / 2);
  const double oy = std::max(0.0, std::abs(ly) - b.height / 2);
  return std::hypot(ox, oy);
}

void validate(const arena_scenario& s) {
  validate_fields(s);
  if (s.change) changed(s);  // checks the change and the arena it makes
}

namespace {

void validate_fields(const arena_scenario& s) {
  check_positive(s.width, "arena.size (width)");
  check_positive(s.height, "arena.size (height)");
  for (const arena_box& b : s.obstacles) {
    const std::string what = fmt::format("obstacle '{}'", b.name);
    check_positive(b.width, what + " width");
    check_positive(b.height, what + " height");
    for (const vec2& c : corners(b)) {
      check(c.x >= -1e-9 && c.y >= -1e-9 && c.x <= s.width + 1e-9 && c.y <= s.height + 1e-9,
            what + " reaches outside the arena");
    }
  }
  const double r = s.robot.radius;
  check_positive(r, "robot.radius");
  check_positive(s.robot.wheel_base, "robot.wheel_base");
  check_positive(s.robot.max_speed, "robot.max_speed");
  check(!s.robot.sensor_angles.empty(), "robot.sensors.angles must list at least one sensor");
  check_positive(s.robot.sensor_range, "robot.sensors.range");
  check_rate(s.robot.sensor_noise, "robot.sensors.noise");
  check_positive(s.robot.detector_range, "robot.detector.range");
  check_positive(s.robot.turn_interval, "robot.search.turn_interval");

  // Bodies: inside the arena (with room for the robot to pass the walls), clear of the
  // obstacles and of each other.
  struct body {
    const char* what;
    vec2 p;
    double radius;
  };
  const body bodies[] = {{"base", s.base, s.base_radius},
                         {"units.blue", s.blue.position, s.blue.radius},
                         {"units.pink", s.pink.position, s.pink.radius},
                         {"enemy.post", s.enemy.post, s.enemy.radius}};
  check_positive(s.base_radius, "base.radius");
  check(s.base_radius >= r, fmt::format("base.radius must be at least robot.radius ({})", r));
  for (const body& b : bodies) {
    check_positive(b.radius, fmt::format("{} radius", b.what));
    check(b.p.x - b.radius >= 0 && b.p.y - b.radius >= 0 && b.p.x + b.radius <= s.width &&
              b.p.y + b.radius <= s.height,
          fmt::format("{} ({}, {}) with radius {} is not inside the {} x {} arena", b.what, b.p.x,
                      b.p.y, b.radius, s.width, s.height));
    for (const arena_box& o : s.obstacles) {
      check(distance_to_box(o, b.p) >= b.radius,
            fmt::format("{} overlaps obstacle '{}'", b.what, o.name));
    }
  }
  for (std::size_t i = 0; i < 4; ++i) {
    for (std::size_t j = i + 1; j < 4; ++j) {
      const double d = std::hypot(bodies[i].p.x - bodies[j].p.x, bodies[i].p.y - bodies[j].p.y);
      check(d >= bodies[i].radius + bodies[j].radius,
            fmt::format("{} and {} overlap", bodies[i].what, bodies[j].what));
    }
  }
  check_positive(s.blue.supply_time, "units.blue.supply_time");
  check_positive(s.pink.supply_time, "units.pink.supply_time");

  check_positive(s.enemy.max_speed, "enemy.max_speed");
  check_positive(s.enemy.sight_range, "enemy.sight_range");
  check_rate(s.enemy.wander_radius, "enemy.wander_radius");
  check_rate(s.enemy.leash, "enemy.leash");

  check_rate(s.battery.per_cm, "battery.drain.per_cm");
  for (std::size_t i = 0; i < num_activities; ++i)
    check_rate(s.battery.per_second[i], "battery.drain." + to_string(static_cast<activity>(i)));
  check(s.battery.medium < 1.0 && s.battery.low < s.battery.medium &&
            s.battery.dead < s.battery.low && s.battery.dead >= 0.0,
        fmt::format("battery thresholds must satisfy 1 > medium > low > dead >= 0, got medium "
                    "{}, low {}, dead {}",
                    s.battery.medium, s.battery.low, s.battery.dead));
  check_rate(s.gripper_fault_rate, "gripper.fault_rate");
  check_rate(s.supply.fail_rate, "supply.fail_rate");
  check_rate(s.supply.contact, "supply.contact");
  check_positive(s.supply.approach_timeout, "supply.approach_timeout");
  check_rate(s.fight.robot_hits_full, "fight.robot_hits.full");
  check_rate(s.fight.robot_hits_empty, "fight.robot_hits.empty");
  check_rate(s.fight.enemy_hits, "fight.enemy_hits");
  check_positive(s.fight.robot_damage, "fight.robot_damage");
  check_positive(s.fight.enemy_damage, "fight.enemy_damage");
  check_rate(s.fight.contact, "fight.contact");
  check(s.fight.robot_hits_full + s.fight.robot_hits_empty > 0.0,
        "fight.robot_hits: the robot can never win (both rates are 0)");
  check_positive(s.max_mission_time, "mission.max_time");
  check(std::isfinite(s.control_rate) && s.control_rate >= 1.0 && s.control_rate <= 1000.0,
        fmt::format("mission.control_rate must be in [1, 1000] Hz, got {}", s.control_rate));
  check(s.physics_oversampling >= 1 && s.physics_oversampling <= 100,
        "mission.physics_oversampling must be in [1, 100]");
}

class arena_reader : detail::yaml_fields {
 public:
  explicit arena_reader(std::string source)
      : yaml_fields(std::move(source), "the arena scenario"), source_(this->source()) {}

  arena_scenario read(const std::string& text) {
    const YAML::Node doc = load_versioned(
        text, "musel-arena", "an arena scenario is a map (musel-arena: 1, name, arena, ...)",
        {{"musel-scenario",
          "this is a scenario of the abstract simulator, not an arena (an arena starts with "
          "'musel-arena: 1'; see docs/arena-format.md)"}});
    arena_scenario s;
    s.source = source_;
    map(doc, "",
        {{"musel-arena", version_one("musel-arena", "arena")},
         {"name", [&](const YAML::Node& v) { s.name = scalar(v, "name"); }},
         {"arena", [&](const YAML::Node& v) { read_arena(v, s); }},
         {"base",
          [&](const YAML::Node& v) {
            map(v, "base",
                {{"position", point(s.base, "base.position")},
                 {"radius", positive(s.base_radius, "base.radius")}});
          }},
         {"units",
          [&](const YAML::Node& v) {
            map(v, "units",
                {{"blue", [&](const YAML::Node& u) { read_unit(u, s.blue, "units.blue"); }},
                 {"pink", [&](const YAML::Node& u) { read_unit(u, s.pink, "units.pink"); }}});
          }},
         {"enemy", [&](const YAML::Node& v) { read_enemy(v, s.enemy); }},
         {"robot", [&](const YAML::Node& v) { read_robot(v, s.robot); }},
         {"battery", [&](const YAML::Node& v) { read_battery(v, s.battery); }},
         {"gripper",
          [&](const YAML::Node& v) {
            map(v, "gripper", {{"fault_rate", rate(s.gripper_fault_rate, "gripper.fault_rate")}});
          }},
         {"supply",
          [&](const YAML::Node& v) {
            map(v, "supply",
                {{"fail_rate", rate(s.supply.fail_rate, "supply.fail_rate")},
                 {"contact", rate(s.supply.contact, "supply.contact")},
                 {"approach_timeout",
                  positive(s.supply.approach_timeout, "supply.approach_timeout")}});
          }},
         {"fight", [&](const YAML::Node& v) { read_fight(v, s.fight); }},
         {"mission",
          [&](const YAML::Node& v) {
            map(v, "mission",
                {{"max_time", positive(s.max_mission_time, "mission.max_time")},
                 {"control_rate",
                  [&](const YAML::Node& n) {
                    const double hz = number(n, "mission.control_rate");
                    if (hz < 1.0 || hz > 1000.0)
                      fail(n,
                           fmt::format("mission.control_rate must be in [1, 1000] Hz, got {}", hz));
                    s.control_rate = hz;
                  }},
                 {"physics_oversampling", [&](const YAML::Node& n) {
                    const long long k = integer(n, "mission.physics_oversampling");
                    if (k < 1 || k > 100)
                      fail(n, fmt::format(
                                  "mission.physics_oversampling must be in [1, 100], got {}", k));
                    s.physics_oversampling = static_cast<unsigned>(k);
                  }}});
          }},
         {"events", [&](const YAML::Node& v) { read_scenario_events(*this, v, s.events); }},
         {"change", [&](const YAML::Node& v) {
            s.change =
                read_scenario_change(*this, v, scalable_arena_fields(), "arena", "{enemy_hits: 2}");
          }}});
    check_document([&] { validate(s); });
    return s;
  }

 private:
  handler positive(double& out, std::string what) {
    return [this, &out, what](const YAML::Node& n) {
      const double v = number(n, what);
      if (v <= 0.0) fail(n, fmt::format("{} must be > 0, got {}", what, v));
      out = v;
    };
  }

  handler level(double& out, std::string what) {
    return [this, &out, what](const YAML::Node& n) {
      const double v = number(n, what);
      if (v < 0.0 || v > 1.0) fail(n, fmt::format("{} must be in [0, 1], got {}", what, v));
      out = v;
    };
  }

  handler angle(double& out, std::string what) {
    return [this, &out, what](const YAML::Node& n) { out = number(n, what) * deg; };
  }

  // A list of exactly `count` numbers.
  std::vector<double> numbers(const YAML::Node& n, const std::string& what, std::size_t count,
                              const char* shape) const {
    if (!n.IsSequence() || n.size() != count) fail(n, fmt::format("{} must be {}", what, shape));
    std::vector<double> out;
    for (const auto& v : n) out.push_back(number(v, what));
    return out;
  }

  handler point(vec2& out, std::string what) {
    return [this, &out, what](const YAML::Node& n) {
      const auto v = numbers(n, what, 2, "a point [x, y] in cm");
      out = {v[0], v[1]};
    };
  }

  handler colour(arena_colour& out, std::string what) {
    return [this, &out, what](const YAML::Node& n) {
      const auto v = numbers(n, what, 3, "a colour [red, green, blue], each in [0, 1]");
      for (double c : v)
        if (c < 0.0 || c > 1.0) fail(n, fmt::format("{}: each channel must be in [0, 1]", what));
      out = {v[0], v[1], v[2]};
    };
  }

  void read_arena(const YAML::Node& node, arena_scenario& s) {
    map(node, "arena",
        {{"size",
          [&](const YAML::Node& n) {
            const auto v = numbers(n, "arena.size", 2, "[width, height] in cm");
            for (double x : v)
              if (x <= 0.0) fail(n, "arena.size: width and height must be > 0");
            s.width = v[0];
            s.height = v[1];
          }},
         {"obstacles", [&](const YAML::Node& n) {
            if (!n.IsSequence()) fail(n, "arena.obstacles must be a list of boxes");
            std::size_t i = 0;
            for (const auto& o : n) {
              arena_box b;
              b.name = fmt::format("#{}", ++i);
              const std::string what = fmt::format("arena.obstacles[{}]", i - 1);
              bool has_center = false, has_size = false;
              map(o, what,
                  {{"name", [&](const YAML::Node& v) { b.name = scalar(v, what + ".name"); }},
                   {"center",
                    [&](const YAML::Node& v) {
                      point(b.center, what + ".center")(v);
                      has_center = true;
                    }},
                   {"size",
                    [&](const YAML::Node& v) {
                      const auto wh = numbers(v, what + ".size", 2, "[width, height] in cm");
                      for (double x : wh)
                        if (x <= 0.0) fail(v, what + ".size: width and height must be > 0");
                      b.width = wh[0];
                      b.height = wh[1];
                      has_size = true;
                    }},
                   {"angle", angle(b.angle, what + ".angle")}});
              if (!has_center) fail(o, what + " needs a center: [x, y]");
              if (!has_size) fail(o, what + " needs a size: [width, height]");
              s.obstacles.push_back(std::move(b));
            }
          }}});
  }

  void read_unit(const YAML::Node& node, arena_unit& u, const std::string& what) {
    map(node, what,
        {{"position", point(u.position, what + ".position")},
         {"radius", positive(u.radius, what + ".radius")},
         {"colour", colour(u.colour, what + ".colour")},
         {"supply_time", positive(u.supply_time, what + ".supply_time")}});
  }

  void read_enemy(const YAML::Node& node, arena_enemy& e) {
    map(node, "enemy",
        {{"post", point(e.post, "enemy.post")},
         {"radius", positive(e.radius, "enemy.radius")},
         {"colour", colour(e.colour, "enemy.colour")},
         {"max_speed", positive(e.max_speed, "enemy.max_speed")},
         {"sight_range", positive(e.sight_range, "enemy.sight_range")},
         {"wander_radius", rate(e.wander_radius, "enemy.wander_radius")},
         {"leash", rate(e.leash, "enemy.leash")}});
  }

  void read_robot(const YAML::Node& node, arena_robot& r) {
    map(node, "robot",
        {{"radius", positive(r.radius, "robot.radius")},
         {"wheel_base", positive(r.wheel_base, "robot.wheel_base")},
         {"max_speed", positive(r.max_speed, "robot.max_speed")},
         {"sensors",
          [&](const YAML::Node& n) {
            map(n, "robot.sensors",
                {{"angles",
                  [&](const YAML::Node& a) {
                    if (!a.IsSequence() || a.size() == 0 || a.size() > 64)
                      fail(a, "robot.sensors.angles must be a list of 1 to 64 angles in degrees");
                    r.sensor_angles.clear();
                    for (const auto& v : a) {
                      const double x = number(v, "robot.sensors.angles");
                      if (x < -180.0 || x > 180.0)
                        fail(v, fmt::format("robot.sensors.angles: {} is not in [-180, 180]", x));
                      r.sensor_angles.push_back(x * deg);
                    }
                  }},
                 {"range", positive(r.sensor_range, "robot.sensors.range")},
                 {"noise", rate(r.sensor_noise, "robot.sensors.noise")}});
          }},
         {"detector",
          [&](const YAML::Node& n) {
            map(n, "robot.detector",
                {{"range", positive(r.detector_range, "robot.detector.range")}});
          }},
         {"search", [&](const YAML::Node& n) {
            map(n, "robot.search",
                {{"turn_interval", positive(r.turn_interval, "robot.search.turn_interval")}});
          }}});
  }

  void read_battery(const YAML::Node& node, arena_battery& b) {
    map(node, "battery",
        {{"thresholds",
          [&](const YAML::Node& t) {
            map(t, "battery.thresholds",
                {{"medium", level(b.medium, "battery.thresholds.medium")},
                 {"low", level(b.low, "battery.thresholds.low")},
                 {"dead", level(b.dead, "battery.thresholds.dead")}});
          }},
         {"drain", [&](const YAML::Node& d) {
            std::vector<entry> rates = {{"per_cm", rate(b.per_cm, "battery.drain.per_cm")}};
            for (std::size_t i = 0; i < num_activities; ++i) {
              const std::string a = to_string(static_cast<activity>(i));
              rates.push_back({a, rate(b.per_second[i], "battery.drain." + a)});
            }
            map(d, "battery.drain", rates);
          }}});
  }

  void read_fight(const YAML::Node& node, arena_fight& f) {
    map(node, "fight",
        {{"robot_hits",
          [&](const YAML::Node& h) {
            map(h, "fight.robot_hits",
                {{"full", rate(f.robot_hits_full, "fight.robot_hits.full")},
                 {"empty", rate(f.robot_hits_empty, "fight.robot_hits.empty")}});
          }},
         {"enemy_hits", rate(f.enemy_hits, "fight.enemy_hits")},
         {"robot_damage", level(f.robot_damage, "fight.robot_damage")},
         {"enemy_damage", level(f.enemy_damage, "fight.enemy_damage")},
         {"contact", rate(f.contact, "fight.contact")}});
  }

  const std::string& source_;
};

}  // namespace

arena_scenario parse_arena_scenario_yaml(const std::string& text, const std::string& source) {
  return arena_reader(source).read(text);
}

arena_scenario read_arena_scenario(const std::filesystem::path& file) {
  return parse_arena_scenario_yaml(detail::read_file(file, "the arena file"), file.string());
}

}  // namespace musel
