// A picture of an arena mission with gnuplot: the arena, the robot's and the enemy's paths
// and where the events happened (axes in metres).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <stdexcept>
#include <string>

#include "musel/robot/report/snapshot.hpp"
#include "robot/report/gnuplot.hpp"
#include "util/text.hpp"

namespace musel {

namespace {

std::string hex(const arena_colour& c) {
  auto channel = [](double v) {
    return static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * 255));
  };
  return fmt::format("#{:02x}{:02x}{:02x}", channel(c.r), channel(c.g), channel(c.b));
}

// Event kinds drawn with one marker each (the legend's entries).
struct marker {
  const char* title;
  int point_type;
  const char* colour;
};

const marker markers[] = {
    {"find (unit or enemy)", 9, "#1b7837"},         // triangle
    {"supply finished / fight won", 7, "#2166ac"},  // filled circle
    {"supply failed / fight lost", 5, "#b2182b"},   // filled square
    {"battery or gripper report", 2, "#e08214"},    // cross
    {"mission end", 6, "#000000"},                  // hollow circle
};

int kind_of(const scenario_events& ev, const std::string& e) {
  if (e == ev.find_blue_unit || e == ev.find_pink_unit || e == ev.find_enemy) return 0;
  if (e == ev.finish_supply || e == ev.win_fight) return 1;
  if (e == ev.fail_supply || e == ev.lose_fight) return 2;
  if (e == ev.battery_medium || e == ev.battery_low || e == ev.battery_dead ||
      e == ev.gripper_fault)
    return 3;
  if (e == ev.return_successfully) return 4;
  return -1;  // commands and start_mission: the path shows them
}

}  // namespace

void write_snapshot_png(const arena_scenario& s, const arena_mission& m,
                        const std::filesystem::path& png, const std::string& gnuplot) {
  const auto program = detail::find_program(gnuplot);
  if (!program)
    throw std::runtime_error(fmt::format(
        "cannot draw {}: gnuplot ('{}') was not found on PATH (scripts/setup.sh installs "
        "gnuplot-nox)",
        png.string(), gnuplot));
  const double k = 0.01;  // cm -> m
  std::string gp;
  // Plot area about 1000 px wide, the legend below it.
  const int height = static_cast<int>(std::lround(1000.0 * s.height / s.width)) + 230;
  gp += fmt::format("set terminal pngcairo size 1100,{} font \"Sans,11\"\nset output outfile\n",
                    height);
  gp += fmt::format(
      "set title {}\n",
      detail::gnuplot_double_quoted(fmt::format(
          "{}: mission {} ({}{}), {:.0f} s, {} events, battery {:.0f} %",
          s.name.empty() ? "arena" : s.name, m.index, to_string(m.outcome),
          m.dcm_lost ? ", DCM lost" : "", m.duration, m.events.size(), 100 * m.final_battery)));
  gp += fmt::format("set xrange [0:{}]\nset yrange [0:{}]\nset size ratio -1\n", s.width * k,
                    s.height * k);
  gp += "set xlabel \"x (m)\"\nset ylabel \"y (m)\"\nset grid lc rgb \"#dddddd\"\n";
  gp += "set key outside below center horizontal maxrows 3 box opaque width 2\nset border lw 3\n";
  int object = 1;
  for (const arena_box& b : s.obstacles) {
    const double c = std::cos(b.angle), sn = std::sin(b.angle);
    const double hx[4] = {-b.width / 2, b.width / 2, b.width / 2, -b.width / 2};
    const double hy[4] = {-b.height / 2, -b.height / 2, b.height / 2, b.height / 2};
    gp += fmt::format("set object {} polygon from ", object++);
    for (int i = 0; i <= 4; ++i) {
      const int j = i % 4;
      if (i) gp += " to ";
      gp += fmt::format("{:.4f},{:.4f}", (b.center.x + c * hx[j] - sn * hy[j]) * k,
                        (b.center.y + sn * hx[j] + c * hy[j]) * k);
    }
    gp += " fc rgb \"#777777\" fs solid 1.0 border lc rgb \"#444444\" front\n";
  }
  auto disc = [&](vec2 p, double r, const std::string& colour, const std::string& style) {
    gp += fmt::format("set object {} circle at {:.4f},{:.4f} size {:.4f} fc rgb \"{}\" {}\n",
                      object++, p.x * k, p.y * k, r * k, colour, style);
  };
  disc(s.base, s.base_radius, "#c7e9c0", "fs solid 0.8 border lc rgb \"#41ab5d\" back");
  disc(s.enemy.post, s.enemy.wander_radius + s.enemy.radius, "#fddbc7",
       "fs transparent solid 0.35 noborder back");
  disc(s.blue.position, s.blue.radius, hex(s.blue.colour), "fs solid 1.0 front");
  disc(s.pink.position, s.pink.radius, hex(s.pink.colour), "fs solid 1.0 front");
  disc(s.enemy.post, s.enemy.radius, hex(s.enemy.colour), "fs empty border lw 2 front");
  if (!m.enemy_trajectory.empty()) {
    // Where the enemy ended: a grey wreck when the robot won a fight against it.
    const bool won =
        std::find(m.events.begin(), m.events.end(), s.events.win_fight) != m.events.end();
    const pose& e = m.enemy_trajectory.back();
    disc({e.x, e.y}, s.enemy.radius, won ? "#595959" : hex(s.enemy.colour), "fs solid 1.0 front");
  }
  gp +=
      fmt::format("set label \"base\" at {:.4f},{:.4f} center front\n", s.base.x * k, s.base.y * k);
  gp += fmt::format("set label \"blue\" at {:.4f},{:.4f} center offset 0,1.2 front\n",
                    s.blue.position.x * k, s.blue.position.y * k);
  gp += fmt::format("set label \"pink\" at {:.4f},{:.4f} center offset 0,1.2 front\n",
                    s.pink.position.x * k, s.pink.position.y * k);
  gp += fmt::format("set label \"enemy post\" at {:.4f},{:.4f} center offset 0,-1.4 front\n",
                    s.enemy.post.x * k, s.enemy.post.y * k);

  // Data blocks: the two paths, then one block per marker kind.
  auto path_block = [&](const char* name, const std::vector<pose>& path) {
    gp += fmt::format("${} << EOD\n", name);
    for (const pose& p : path) gp += fmt::format("{:.4f} {:.4f}\n", p.x * k, p.y * k);
    if (path.empty()) gp += "NaN NaN\n";
    gp += "EOD\n";
  };
  path_block("robot", m.trajectory);
  path_block("enemy", m.enemy_trajectory);
  constexpr std::size_t n_markers = std::size(markers);
  std::string blocks[n_markers];
  std::size_t counts[n_markers] = {};
  for (std::size_t i = 0; i < m.events.size() && i < m.event_poses.size(); ++i) {
    const int kind = kind_of(s.events, m.events[i]);
    if (kind < 0) continue;
    blocks[kind] += fmt::format("{:.4f} {:.4f}\n", m.event_poses[i].x * k, m.event_poses[i].y * k);
    ++counts[kind];
  }
  if (m.outcome != mission_outcome::returned && !m.event_poses.empty()) {
    blocks[4] +=
        fmt::format("{:.4f} {:.4f}\n", m.event_poses.back().x * k, m.event_poses.back().y * k);
    ++counts[4];
  }
  for (std::size_t j = 0; j < n_markers; ++j) {
    gp += fmt::format("$m{} << EOD\n{}{}EOD\n", j, blocks[j], counts[j] ? "" : "NaN NaN\n");
  }
  gp += "plot $robot using 1:2 with lines lw 1.5 lc rgb \"#252525\" title \"robot path\", \\\n";
  gp += "     $enemy using 1:2 with lines lw 1 lc rgb \"#d6604d\" title \"enemy path\"";
  for (std::size_t j = 0; j < n_markers; ++j) {
    gp += fmt::format(
        ", \\\n     $m{} using 1:2 with points pt {} ps 2 lw 2 lc rgb \"{}\" title {}", j,
        markers[j].point_type, markers[j].colour,
        detail::gnuplot_double_quoted(fmt::format("{} ({})", markers[j].title, counts[j])));
  }
  gp += "\n";

  const std::filesystem::path dir =
      png.has_parent_path() ? png.parent_path() : std::filesystem::path(".");
  const std::string stem = png.filename().string();
  const std::string script = "." + stem + ".gp";
  const std::string tmp = "." + stem + ".tmp";
  {
    std::ofstream out(dir / script, std::ios::binary);
    if (!out) throw std::runtime_error(fmt::format("cannot write {}", (dir / script).string()));
    out << gp;
  }
  const auto outcome = detail::run_gnuplot(*program, dir, script, tmp);
  std::error_code ec;
  std::filesystem::remove(dir / script, ec);
  if (!outcome.ok || !std::filesystem::exists(dir / tmp)) {
    std::filesystem::remove(dir / tmp, ec);
    throw std::runtime_error(
        fmt::format("gnuplot failed to draw {}: {}", png.string(),
                    outcome.message.empty() ? "no picture written" : outcome.message));
  }
  std::filesystem::rename(dir / tmp, png, ec);
  if (ec) {
    std::filesystem::remove(dir / tmp, ec);
    throw std::runtime_error(fmt::format("cannot write {}", png.string()));
  }
}

}  // namespace musel
